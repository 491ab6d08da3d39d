"""A child for tests/sim/test_zygote.py, run as `python -m tests.sim.zygote_child CODE`:
prints what it is (argv, its parent, one environment variable, its command line) as JSON, then
exits with CODE; with "raise" it raises instead, and with "wait" it waits for a signal."""

import json
import os
import signal
import sys
from pathlib import Path

cmdline = Path(f"/proc/{os.getpid()}/cmdline").read_bytes().replace(b"\0", b" ").decode()
facts = {"argv": sys.argv[1:], "ppid": os.getppid(), "env": os.environ.get("ZYGOTE_TEST")}
print(json.dumps(facts | {"cmdline": cmdline.strip(), "name": __name__}), flush=True)
what = sys.argv[1]
if what == "raise":
    raise RuntimeError("raised on purpose")
if what == "wait":
    signal.pause()
sys.exit(int(what))
