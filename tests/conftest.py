import os

# Offscreen rendering on CPU machines: must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import signal  # noqa: E402

# A shell's background job (`nohup pytest ... &`) starts with SIGINT ignored, and an ignored
# signal stays ignored in every child: the Ctrl-C tests' walter processes would then install
# no KeyboardInterrupt handler. Give the suite the handler a foreground run has (children
# get the default disposition back at exec).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
