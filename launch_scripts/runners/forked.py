"""Live node processes forked from a warmed runner, and the look for another graph beside it.

A node process started by exec pays, each on its own, Python's start, numpy, numba and its
registry, its block's modules and compiled kernels (about 1.9 s of CPU each, six of them on
two cores). The runner needs the same modules anyway (a scenario's possible-geometry check
initialises numba). So, when it may, the live runner builds every block of the run once
(:func:`warm_blocks`: what each node loads when it is built, then released), imports the ROS
interface classes and their type supports (:func:`preload_interfaces`: plain Python and C
libraries, no rclpy, no thread), freezes its heap (:func:`freeze_heap`) and forks one child
per node. Each child is an OS process of its own, like ``ros2 run``'s: it imports rclpy, builds
its node and joins the domain by itself (its own rclpy Context and DDS participant, started
after the fork), and runs the executable's ``main`` (the console-script target of the graph
description) with the command line it would have been exec'ed with. No rclpy state is shared:
the runner imports rclpy only after its last fork.

Forking is only safe from a process with one thread (a thread that holds a lock at the fork
leaves it held in the child forever): :func:`fork_allowed` says so from ``/proc``, and the
runner falls back to exec otherwise (an in-process caller that already imported rclpy, a test
harness with threads), and when the executable is not this interpreter's own (a colcon
install: the copy ``ros2 run`` finds is run as it is). ``FSW_CELL_LIVE_START=exec`` asks for
exec always.

The look for another graph in the domain (:func:`start_look`) needs rclpy, so it runs in a
forked child too, started before the scenario is resolved: its second of discovery overlaps
the runner's own start-up instead of following it.
"""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import traceback
from typing import Any, Callable, Iterable, Mapping, Sequence

START_ENV = 'FSW_CELL_LIVE_START'


def os_threads() -> int:
    """OS threads of this process (``/proc/self/status``; 0 when it cannot be read)."""
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('Threads:'):
                    return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def fork_allowed() -> str | None:
    """Why this process must not fork its node processes, or None when it may (Linux, one OS
    thread, rclpy not imported, ``FSW_CELL_LIVE_START`` not ``exec``)."""
    if os.environ.get(START_ENV, 'fork') == 'exec':
        return f'{START_ENV}=exec'
    if not sys.platform.startswith('linux') or not hasattr(os, 'fork'):
        return 'not Linux'
    if 'rclpy' in sys.modules:
        return 'rclpy is imported in the runner'
    threads = os_threads()
    if threads != 1:
        return f'the runner has {threads} threads'
    return None


class ForkedProcess:
    """A child forked by :func:`fork_main`: the part of :class:`subprocess.Popen` the live
    runner uses (``pid``, ``returncode``, ``poll``, ``wait``, ``send_signal``, ``kill``)."""

    def __init__(self, pid: int, args: Sequence[str]) -> None:
        self.pid = pid
        self.args = list(args)
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:   # reaped elsewhere: its status is lost
                self.returncode = 255
                return self.returncode
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            time.sleep(0.005)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _child_setup(log: int | None, env: Mapping[str, str], keep: Iterable[int] = (),
                 name: str = '') -> None:
    """In a forked child: output to the descriptor ``log`` (fds 1 and 2, and new
    ``sys.stdout``/``sys.stderr`` on them, whatever the parent had put there), every other
    descriptor but 0 and ``keep`` closed, as ``Popen(close_fds=True)`` leaves them; the
    environment ``env``; the signals a new interpreter would have (an inherited SIG_IGN kept,
    as exec keeps it); death with the parent (``PR_SET_PDEATHSIG``); ``name`` as the process's
    name (``PR_SET_NAME``: what ``top`` and ``pgrep`` show, as for an exec'ed executable)."""
    if log is not None:
        os.dup2(log, 1)
        os.dup2(log, 2)
    keep = set(keep) | {0, 1, 2}
    for entry in os.listdir('/proc/self/fd'):
        n = int(entry)
        if n not in keep:
            try:
                os.close(n)
            except OSError:
                pass
    sys.stdout = open(1, 'w', closefd=False, buffering=1, errors='backslashreplace')
    sys.stderr = open(2, 'w', closefd=False, buffering=1, errors='backslashreplace')
    os.environ.clear()
    os.environ.update(env)
    for sig, default in ((signal.SIGINT, signal.default_int_handler),
                         (signal.SIGTERM, signal.SIG_DFL)):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, default)
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    if name:
        libc.prctl(15, ctypes.c_char_p(name.encode()[:15]), 0, 0, 0)  # PR_SET_NAME


def _exit_code(exc: SystemExit) -> int:
    """The exit status ``sys.exit(code)`` gives a process."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code & 0xFF
    print(exc.code, file=sys.stderr)
    return 1


def _fork(child: Callable[[], Any], argv: Sequence[str], env: Mapping[str, str],
          log: int | None = None, keep: Iterable[int] = ()) -> ForkedProcess:
    """Fork a child that sets itself up (:func:`_child_setup`: output to ``log``, descriptors
    but ``keep`` closed, environment ``env``, the name of ``argv[0]``), runs ``child()`` and
    exits with what it gives: 0, the ``sys.exit`` code, 130 for an interrupt, 1 for any other
    exception (its traceback in the log). The child never returns into the caller; the parent
    gets the child as a :class:`ForkedProcess`."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    pid = os.fork()
    if pid:
        return ForkedProcess(pid, argv)
    code = 1
    try:
        _child_setup(log, env, keep, name=Path(argv[0]).name)
        child()
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc)
    except KeyboardInterrupt:
        code = 130
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def fork_main(target: str, argv: Sequence[str], env: Mapping[str, str], log: Path
              ) -> ForkedProcess:
    """Fork a child that runs ``target`` (``module:function``, a console-script target) as the
    process ``argv`` would: ``sys.argv = argv``, environment ``env``, stdout and stderr to
    ``log``; its exit status is what the function's ``sys.exit`` (or an uncaught exception: 1,
    the traceback in the log) says."""
    module, _, func = target.partition(':')

    def run() -> None:
        sys.argv = list(argv)
        main: Callable[[], Any] = getattr(importlib.import_module(module), func)
        main()

    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
    try:
        return _fork(run, argv, env, log=fd)
    finally:
        os.close(fd)


def warm_blocks(build: Iterable[Callable[[], Any]], master: Callable[[], Any] | None = None
                ) -> None:
    """Build each block once and release it (``close``): the modules and compiled kernels stay
    loaded for the children to inherit; a socket or thread a block opens is closed again. The
    ``master`` block is also started and advanced once (its step kernels). A block that cannot
    be built is left for its node to report."""
    for make in ([master] if master is not None else []) + list(build):
        try:
            block = make()
            if make is master:
                block.start()
                block.advance()
        except Exception:   # the node reports it, with its own message, when it builds it
            continue
        close = getattr(block, 'close', None)
        if close is not None:
            close()
        del block


def freeze_heap() -> None:
    """Collect, then move everything this process holds into the collector's permanent
    generation (``gc.freeze``), right before the forks: a child's collections then walk only
    what it allocates itself, instead of touching (and so copying) every page it inherited."""
    import gc
    gc.collect()
    gc.freeze()


#: Interfaces every rclpy node of the cell creates besides its topics' (parameter services and
#: events, the log, the type-description service, the start gate's Trigger).
NODE_INTERFACES = (
    'rcl_interfaces/msg/ParameterEvent', 'rcl_interfaces/msg/Log',
    'rcl_interfaces/srv/DescribeParameters', 'rcl_interfaces/srv/GetParameters',
    'rcl_interfaces/srv/GetParameterTypes', 'rcl_interfaces/srv/ListParameters',
    'rcl_interfaces/srv/SetParameters', 'rcl_interfaces/srv/SetParametersAtomically',
    'type_description_interfaces/srv/GetTypeDescription', 'rosgraph_msgs/msg/Clock',
    'std_srvs/srv/Trigger')


def preload_interfaces(types: Iterable[str]) -> int:
    """Import the Python classes of ROS interfaces ``types`` (``pkg/msg/Name``,
    ``pkg/srv/Name``) and their C type support, which needs no rclpy and starts no thread, so
    that forked children find them loaded (about 0.3 s of CPU each otherwise: the generated
    modules, ``rosidl_generator_py`` and the type-support libraries); returns how many were
    loaded. A type this install lacks is left for its node to report."""
    n = 0
    for name in dict.fromkeys([*types, *NODE_INTERFACES]):
        pkg, kind, cls = name.split('/')
        try:
            found = getattr(importlib.import_module(f'{pkg}.{kind}'), cls)
        except (ImportError, AttributeError):
            continue
        parts = [found] if kind == 'msg' else [found, found.Request, found.Response,
                                               getattr(found, 'Event', None)]
        for part in parts:
            if part is not None:
                part.__class__.__import_type_support__()
        n += 1
    # inspect's table of module files (rclpy's logger looks the caller's module up): built
    # here once for every module loaded so far instead of in each child.
    import inspect
    inspect.getmodule(inspect.currentframe())
    return n


# --- the look for another graph ---------------------------------------------------------------

class Look:
    """A running look (:func:`start_look`); :meth:`result` waits for it."""

    def __init__(self, proc: ForkedProcess | None, fd: int, stop: int = -1,
                 here: Callable[[], dict[str, Any]] | None = None) -> None:
        self.proc = proc
        self.fd = fd
        self.stop = stop
        self._here = here
        self._result: dict[str, Any] | None = None

    def result(self, timeout: float = 30.0) -> dict[str, Any]:
        """``{'nodes': [names], 'publishers': {topic: count}}`` as discovery showed them after
        the look.

        Raises
        ------
        RuntimeError
            The look failed (its error) or did not answer within ``timeout``.
        """
        if self._result is None:
            doc = self._here() if self._here is not None else self._read(timeout)
            if 'nodes' not in doc:
                raise RuntimeError(f'the look for another ROS graph failed: '
                                   f'{doc.get("error", "no answer")}')
            self._result = doc
        return self._result

    def _read(self, timeout: float) -> dict[str, Any]:
        import select
        if self.stop >= 0:   # look no longer than this (at least its seconds)
            os.close(self.stop)
            self.stop = -1
        chunks = []
        end = time.monotonic() + timeout
        try:
            while True:
                left = end - time.monotonic()
                if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                    return {'error': f'no answer in {timeout:g} s'}
                chunk = os.read(self.fd, 65536)
                if not chunk:
                    break
                chunks.append(chunk)
        finally:
            self.close()
        try:
            doc: dict[str, Any] = json.loads(b''.join(chunks) or b'{}')
        except ValueError:
            doc = {}
        return doc

    def close(self) -> None:
        """Forget the look (its child is waited for)."""
        if self.stop >= 0:
            os.close(self.stop)
            self.stop = -1
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
        if self.proc is not None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait()
            self.proc = None


def _look(seconds: float, topics: Sequence[str], until: int = -1) -> dict[str, Any]:
    """Join the domain, discover for ``seconds`` and then until the descriptor ``until`` reads
    end of file (the caller wants the answer; -1: not at all), say what is there."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from launch_scripts.ros.env import apply_defaults
    apply_defaults()
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('fsw_cell_look', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        import select
        end = time.monotonic() + seconds
        while time.monotonic() < end or (until >= 0 and not select.select([until], [], [], 0)[0]):
            ex.spin_once(timeout_sec=0.02)
        out = {'nodes': [n for n in node.get_node_names() if n != 'fsw_cell_look'],
               'publishers': {t: node.count_publishers(t) for t in topics}}
        ex.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        return out
    finally:
        rclpy.try_shutdown(context=ctx)


def _look_doc(seconds: float, topics: Sequence[str], until: int = -1) -> dict[str, Any]:
    try:
        return _look(seconds, topics, until)
    except Exception as exc:  # reported by Look.result()
        return {'error': f'{type(exc).__name__}: {exc}'}


def start_look(seconds: float, topics: Sequence[str]) -> Look:
    """Look at what else is in this ROS domain and which of ``topics`` have publishers: in a
    child forked now, for at least ``seconds`` and until :meth:`Look.result` asks (so the look
    lasts as long as the caller's start-up, which costs nothing: discovery of a participant
    that is already running can take up to its announcement period, 3 s), with rclpy kept out
    of the caller; or, when the caller must not fork (:func:`fork_allowed`), in this process
    for ``seconds`` when :meth:`Look.result` is called."""
    if fork_allowed() is not None:
        return Look(None, -1, here=lambda: _look_doc(seconds, topics))
    r, w = os.pipe()
    stop_r, stop_w = os.pipe()

    def answer() -> None:
        data = json.dumps(_look_doc(seconds, topics, stop_r)).encode()
        while data:
            data = data[os.write(w, data):]

    try:
        proc = _fork(answer, ['fsw_cell_look'], dict(os.environ), keep=(w, stop_r))
    finally:
        os.close(w)
        os.close(stop_r)
    return Look(proc, r, stop=stop_w)
