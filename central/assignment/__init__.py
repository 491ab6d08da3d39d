"""Pure allocators: they take costs and return assignments; no transport, no clock."""
