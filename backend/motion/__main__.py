"""``python -m backend.motion CHANNEL_FD SHARED_FD PRIORITY``: the motion process (started by
the service, see :mod:`backend.motion.process`). It takes its scheduling first, so that its
imports (numpy, numba, scipy: about 1.4 s of CPU) are not slowed by a loaded machine."""

import sys

from backend.motion.scheduling import request_realtime

_scheduling = request_realtime(int(sys.argv[3]) if len(sys.argv) > 3 else 0)

from backend.motion.process import main  # noqa: E402 - after the scheduling, on purpose

sys.exit(main(sys.argv[1:3], scheduling=_scheduling))
