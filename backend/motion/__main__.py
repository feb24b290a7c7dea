"""``python -m backend.motion CHANNEL_FD SHARED_FD PRIORITY``: the motion process (started by
the service, see :mod:`backend.motion.process`). Its imports (numpy, numba, scipy: about
1.4 s of CPU) run at a raised nice level, not yet at real-time priority, so that a starting
motion process never holds a core against another one's ticks; ``SCHED_FIFO`` comes once the
loop is about to run."""

import sys

from backend.motion.scheduling import raise_nice

raise_nice()

from backend.motion.process import main  # noqa: E402 - after the nice level, on purpose

sys.exit(main(sys.argv[1:3], priority=int(sys.argv[3]) if len(sys.argv) > 3 else 0))
