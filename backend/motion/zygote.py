"""``python -m backend.motion.zygote CONTROL_FD``: the process that motion processes are forked
from (started and asked by :mod:`backend.motion.forker`).

A motion process started as ``python -m backend.motion`` spends about 1.2 s of CPU before its
first tick: the interpreter, numpy and numba (0.7 s of imports) and the numba kernels it loads
from the cache (0.3-0.5 s). This process pays that once, at a raised nice level and before
any motion process needs it, then forks one motion process per request: the child starts
with every module imported and every kernel loaded, runs :func:`backend.motion.process.main`
on the descriptors it was sent, and is a motion process like any other (its own pid, its
real-time priority asked for after the fork, the same channel and shared block).

The protocol, on a ``SOCK_SEQPACKET`` socket: the zygote sends ``ready`` once loaded; a
request is the real-time priority in ASCII with five descriptors (the channel's motion end,
the shared block, the write end of a status pipe, the service's stdout and stderr, which the
child takes as its own: a motion process writes where the service writes now, not where it
wrote when the zygote started); the answer is the child's pid (``<i``) with a pidfd of it,
or 0 and no descriptor when it cannot fork. When a child exits, the zygote writes its wait
status (``<i``) to that child's status pipe and closes it. When the service closes the
socket (or dies), the zygote forks no more and exits once its children have exited: they
stop their own motion when the service is gone (:mod:`backend.motion.process`), and it is
there to reap them. The environment and the working directory are the service's at the
zygote's start.

The zygote runs no other thread (a fork copies only the calling thread, and a lock another
thread held would stay locked in the child): OpenBLAS, which numpy loads, is held to one
thread (``OPENBLAS_NUM_THREADS=1``, also in the motion processes it forks: they multiply no
large matrices), and a fork is refused while the process has more than one task.
"""

import os

from backend.motion.scheduling import raise_nice

raise_nice()  # before the heavy imports, as python -m backend.motion does
os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy: no BLAS threads (docstring)

import gc  # noqa: E402 - after the nice level, on purpose
import select  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import struct  # noqa: E402
import sys  # noqa: E402

from backend.motion.process import main as motion_main  # noqa: E402
from pedestal_core.warmup import warm_console_kernels  # noqa: E402

READY = b"ready"
INT = struct.Struct("<i")


def _reap(children: dict[int, tuple[int, int]], pidfd: int) -> None:
    """The child behind ``pidfd`` has exited: its wait status to its status pipe."""
    pid, status_w = children.pop(pidfd)
    _, status = os.waitpid(pid, 0)
    try:
        os.write(status_w, INT.pack(status))
    except OSError:  # nobody reads it any more (the service is gone)
        pass
    os.close(status_w)
    os.close(pidfd)


def _one_task() -> bool:
    """No other thread in this process (without /proc to tell: refuse, and the service
    starts its motion process on its own)."""
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


def _answer(control: socket.socket, pid: int, pidfd: int | None) -> bool:
    """The pid (and its pidfd) to the service; False if the service is gone."""
    try:
        socket.send_fds(control, [INT.pack(pid)], [] if pidfd is None else [pidfd])
    except OSError:
        return False
    return True


def _refuse(control: socket.socket, fds: list[int]) -> bool:
    """Answer a request with 0 (nothing forked) and close its descriptors; False (and the
    socket closed) if the service is gone."""
    for fd in fds:
        os.close(fd)
    if _answer(control, 0, None):
        return True
    control.close()
    return False


def serve(control: socket.socket) -> tuple[list[str], int] | None:
    """Fork on request until the service closes ``control`` and every child has exited.
    Returns None in the zygote; in a forked child, the motion process's arguments (its
    descriptors) and priority."""
    children: dict[int, tuple[int, int]] = {}  # pidfd -> (pid, status pipe's write end)
    open_ = True
    while open_ or children:
        watched = [*children, *([control.fileno()] if open_ else [])]
        poller = select.poll()
        for fd in watched:
            poller.register(fd, select.POLLIN)
        for fd, _event in poller.poll():
            if fd != control.fileno():
                _reap(children, fd)
                continue
            try:
                message, fds, _flags, _addr = socket.recv_fds(control, 64, 5)
            except OSError:
                message, fds = b"", []
            if not message:
                for extra in fds:
                    os.close(extra)
                open_ = False  # the service is gone: reap the children, then exit
                continue
            if len(fds) != 5 or not message.isdigit() or not _one_task():
                open_ = _refuse(control, fds)
                continue
            channel_fd, shared_fd, status_w, out_fd, err_fd = fds
            try:
                pid = os.fork()
            except OSError:  # EAGAIN, ENOMEM: refused, the zygote lives on
                open_ = _refuse(control, fds)
                continue
            if pid == 0:  # the motion process
                control.close()
                os.close(status_w)
                for sibling_fd, (_, sibling_w) in children.items():
                    os.close(sibling_fd)
                    os.close(sibling_w)
                for target, fd_ in ((1, out_fd), (2, err_fd)):
                    os.dup2(fd_, target)
                    os.close(fd_)
                return [str(channel_fd), str(shared_fd)], int(message)
            for fd_ in (channel_fd, shared_fd, out_fd, err_fd):
                os.close(fd_)
            pidfd = os.pidfd_open(pid)  # the child is not reaped before this loop reaps it
            children[pidfd] = (pid, status_w)
            open_ = _answer(control, pid, pidfd)
            if not open_:
                control.close()  # the service is gone: reap the children, then exit
    return None


def _name(name: str) -> None:
    """The process's name in ``ps``, ``top`` and ``pgrep`` (its command line stays the
    zygote's: a fork cannot change it)."""
    try:
        with open("/proc/self/comm", "w", encoding="ascii") as comm:
            comm.write(name)
    except OSError:
        pass


def main(args: list[str]) -> int:
    _name("pedestal-zygote")
    control = socket.socket(fileno=int(args[0]))
    control.setblocking(True)
    # Ctrl-C in a terminal reaches the whole process group: the service answers it (and
    # closes the socket, which ends this process)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_console_kernels()
    gc.collect()
    gc.freeze()  # what every child inherits, out of the cyclic collector's sight
    control.send(READY)
    job = serve(control)
    if job is None:
        return 0
    motion_args, priority = job
    _name("pedestal-motion")
    return motion_main(motion_args, priority=priority)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:2]))
