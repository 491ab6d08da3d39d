import gc
import sys

# No cyclic collection while the modules load (numpy, scipy, numba, zenoh: millions of objects,
# none of them garbage): run_client collects once, freezes them and turns it back on
# (messages/transport.py settle_heap), before the process does anything else.
gc.disable()

from messages.lazy_imports import defer_filterpy_stats  # noqa: E402

defer_filterpy_stats()  # scipy.stats (1 s of start-up) only if a likelihood is ever read

from central.process import main  # noqa: E402 (after gc.disable and the deferral)

sys.exit(main())
