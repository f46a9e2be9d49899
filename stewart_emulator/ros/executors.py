"""The executor every node of the project spins on, and the in-process context.

rclpy's two single-threaded executors both cost more than the work they run on this kind of
machine (2 cores, measured by ``stewart-emulator bench``, area ``ros``):

- ``SingleThreadedExecutor`` builds a new wait set, a ``Task`` and a coroutine for every
  callback it runs, and walks every entity of every node to find it: about 0.4 ms per
  message delivered, so a 500 Hz pipeline with ~16 message events per tick needs ~3 cores;
- ``EventsExecutor`` (experimental in Jazzy) spins a whole core, even for one 10 Hz timer.

:class:`LeanExecutor` keeps rclpy's semantics for the entities our nodes use (timers,
subscriptions, services, clients, guard conditions, waitables such as QoS events, tasks)
but keeps one wait set, rebuilt only when the executor's guard condition says that entities
were added or removed, and runs *every* entity that is ready after one wait, in a fixed
order (timers, then subscriptions, then the rest), calling the callbacks directly.  So one
wake-up serves all that is due, and a busy timer can never starve a subscription: each
wait takes what has arrived.  It is single-threaded and not reentrant, like
``SingleThreadedExecutor``; callbacks must not be coroutines (none of ours is; a coroutine
callback is run to completion, which suits rclpy's services and clients).

A subscription in a :class:`PolledGroup` (made by :func:`create_polled_subscription`) is
left out of the wait set: its node takes what it holds with :func:`drain` from a timer it
has anyway (the IMU at its tick, the recorder at its flush).  Between processes a message
taken by a poll costs about a third of one that wakes the executor (bench ``ros``: 28-31
against 71-88 us a message on the 2-core VM), and the messages of a tick arrive in bursts
that one poll takes together.  Under rclpy's own executors such a subscription is an
ordinary one: its callback receives each message as it comes, so a node works either way.

``STEWART_EXECUTOR=single`` or ``events`` selects one of rclpy's instead (for comparison).

The lean executor reaches into rclpy: its C wait set and entity handles, the ``Executor``
base class's private attributes, a subscription's callback type, a waitable's futures
(:data:`LEAN_REQUIREMENTS`).  :func:`make_executor` checks them once per process
(:func:`lean_executor_problems`: attributes, then one wait on a wait set of the first
context); on an rclpy that lacks one it logs one warning naming the first problem and
returns rclpy's ``SingleThreadedExecutor`` instead, so the nodes still run, at rclpy's cost
(``constraints.txt`` holds the versions the suite passed with).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor

try:  # rclpy internals: where they are gone, make_executor falls back (module docstring)
    from rclpy.executors import TimeoutObject
except ImportError:  # pragma: no cover
    class TimeoutObject:  # type: ignore[no-redef]  # nothing passes one then
        timeout = None
try:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
except ImportError:  # pragma: no cover
    _rclpy = None

#: Executors that :func:`make_executor` can build, by ``STEWART_EXECUTOR`` value.
EXECUTOR_KINDS = ("lean", "single", "events")


@dataclass
class _Plan:
    """The wait set and what is in it: (handle, pointer, entity) triples per kind."""

    wait_set: Any
    timers: list
    subscriptions: list
    services: list
    clients: list
    guards: list
    waitables: list


class PolledGroup(MutuallyExclusiveCallbackGroup):
    """The callback group of subscriptions that :class:`LeanExecutor` does not wait on: their
    node takes the messages itself with :func:`drain`."""


def create_polled_subscription(node, msg_type, topic: str, qos, on_message: Callable,
                               group: PolledGroup | None = None):
    """A raw subscription whose messages ``node`` takes with :func:`drain`;
    ``on_message(data: bytes, info: dict)`` receives each (``info``: rmw's message info,
    ``received_timestamp`` in ns among it).  It has no QoS event handlers: with Fast DDS an
    event handler in the wait set wakes it on every message of its subscription, which is
    what polling saves (the caller checks QoS compatibility itself where it matters)."""
    return node.create_subscription(
        msg_type, topic, on_message, qos, raw=True, callback_group=group or PolledGroup(),
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))


def create_identified_subscription(node, msg_type, topic: str, qos, on_message: Callable,
                                   polled: bool = False, group=None):
    """A raw subscription whose callback ``on_message(data: bytes, info: dict)`` gets the
    publisher's GID as ``info["publisher_gid"]`` (16 bytes) with every message, taken through
    rcl by :mod:`stewart_emulator.ros.identity` (rclpy's own take drops it).  ``polled``: its
    node takes the messages with :func:`drain` (as :func:`create_polled_subscription`).

    Under rclpy's own executors, or where :func:`~stewart_emulator.ros.identity.probe` finds
    no way to read the GID, ``info`` has no ``publisher_gid``: the caller must then treat the
    sender as unknown (``ros/commander.py`` does)."""
    from stewart_emulator.ros.identity import probe

    if polled:
        sub = create_polled_subscription(node, msg_type, topic, qos, on_message, group)
    else:
        sub = node.create_subscription(msg_type, topic, on_message, qos, raw=True,
                                       callback_group=group)
    sub._stewart_take = probe()[0]  # None: the ordinary take, no GID
    return sub


def _take(sub, handle):
    """The next message of ``sub`` as ``(data, info)`` (None: none), with the publisher's GID
    for an identified subscription."""
    take = getattr(sub, "_stewart_take", None)
    if take is not None:
        return take(handle)
    with handle:
        return handle.take_message(sub.msg_type, sub.raw)


def drain(sub, limit: int = 100_000) -> int:
    """Take every message ``sub`` holds now (at most ``limit``) and hand each to its
    callback with its message info; returns how many.  A destroyed subscription holds none."""
    handle, cb, n = sub.handle, sub.callback, 0
    while n < limit:
        try:
            taken = _take(sub, handle)
        except InvalidHandle:
            return n
        if taken is None:
            return n
        n += 1
        cb(*taken)
    return n


def _is_coroutine(result: Any) -> bool:
    return hasattr(result, "send") and hasattr(result, "throw")


class LeanExecutor(Executor):
    """A single-threaded executor with one reused wait set (see the module docstring).

    The wait set is rebuilt whenever entities may have changed: a node added or removed, an
    entity created or destroyed (rclpy wakes the executor for each) -- and a callback that
    changes them ends the pass, so nothing of a removed node or a destroyed entity runs
    afterwards.  A callback that returns a coroutine (rclpy allows async callbacks) becomes
    a task, run as its futures complete; an exception raised in a task is raised from
    :meth:`spin_once`, as rclpy does.  :meth:`shutdown` from another thread waits for a
    running :meth:`spin_once` to leave the wait.

    ``counts`` holds how many callbacks of each kind it ran (``timer``, ``subscription``,
    ``service``, ``client``, ``guard``, ``waitable``, ``task``) and ``wakeups`` how many
    waits returned, so a node's message events per tick can be read off.
    """

    #: Messages taken from one subscription per wake-up at most.
    MAX_TAKE = 64

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self._plan: _Plan | None = None
        self._spinning = threading.RLock()  # a callback may shut the executor down
        self.counts: Counter = Counter()
        self.wakeups = 0

    # -- entities -------------------------------------------------------------------------
    def add_node(self, node) -> bool:
        added = super().add_node(node)
        self._plan = None
        return added

    def remove_node(self, node) -> None:
        super().remove_node(node)
        self._plan = None

    def wake(self) -> None:
        """Entities were created or destroyed (rclpy calls this): rebuild the wait set."""
        self._plan = None
        super().wake()

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop; from another thread, wait for a running :meth:`spin_once` first (it holds
        the guard conditions that shutting down destroys)."""
        self._is_shutdown = True
        if self._guard is not None:
            self._guard.trigger()
        with self._spinning:
            return super().shutdown(timeout_sec)

    def _rebuild(self) -> _Plan:
        subs, timers, services, clients, guards, waitables = [], [], [], [], [], []
        for node in self.get_nodes():
            subs += [s for s in node.subscriptions
                     if not isinstance(s.callback_group, PolledGroup)]
            timers += node.timers
            services += node.services
            clients += node.clients
            guards += node.guards
            waitables += node.waitables
        guards += [self._guard, self._sigint_gc]
        extra = [0] * 6
        for w in waitables:
            n = w.get_num_entities()
            for i, k in enumerate(("num_subscriptions", "num_guard_conditions", "num_timers",
                                   "num_clients", "num_services", "num_events")):
                extra[i] += getattr(n, k)
        ws = _rclpy.WaitSet(len(subs) + extra[0], len(guards) + extra[1],
                            len(timers) + extra[2], len(clients) + extra[3],
                            len(services) + extra[4], extra[5], self._context.handle)

        def triples(entities):
            return [(e.handle, e.handle.pointer, e) for e in entities]

        return _Plan(ws, triples(timers), triples(subs), triples(services), triples(clients),
                     triples(guards), waitables)

    # -- spinning -------------------------------------------------------------------------
    def spin_once(self, timeout_sec: float | TimeoutObject | None = None) -> None:
        """Wait until something is ready (at most ``timeout_sec``; None or negative:
        forever; 0: not at all) and run every callback that is ready then."""
        if isinstance(timeout_sec, TimeoutObject):
            timeout_sec = timeout_sec.timeout
        deadline = None if timeout_sec is None or timeout_sec < 0 else \
            time.monotonic() + timeout_sec
        with self._spinning:
            while not self._is_shutdown:
                left = -1 if deadline is None else max(0, int((deadline - time.monotonic())
                                                              * 1e9))
                if self._wait_and_run(left) or (deadline is not None
                                                and time.monotonic() >= deadline):
                    return

    def _wait_and_run(self, timeout_ns: int) -> bool:
        """One wait and what it found; True when a callback ran (or the executor is done)."""
        if self._plan is None:
            self._plan = self._rebuild()
        plan = self._plan
        ws = plan.wait_set
        try:
            ws.clear_entities()
            for h, _, _ in plan.subscriptions:
                ws.add_subscription(h)
            for h, _, _ in plan.timers:
                ws.add_timer(h)
            for h, _, _ in plan.services:
                ws.add_service(h)
            for h, _, _ in plan.clients:
                ws.add_client(h)
            for h, _, _ in plan.guards:
                ws.add_guard_condition(h)
            for w in plan.waitables:
                w.add_to_wait_set(ws)
        except (InvalidHandle, RuntimeError):  # an entity destroyed from another thread
            self._plan = None
            return False
        ws.wait(timeout_ns)
        if self._is_shutdown:
            return True
        if not self._context.ok():
            raise ExternalShutdownException()
        self.wakeups += 1
        before = sum(self.counts.values())
        self._run_ready(plan, ws)
        self._run_tasks()
        return sum(self.counts.values()) > before

    def spin_once_until_future_complete(self, future, timeout_sec=None) -> None:
        future.add_done_callback(lambda _: self.wake())
        self.spin_once(timeout_sec)

    # -- running what is ready ------------------------------------------------------------
    def _stale(self, plan: _Plan) -> bool:
        """A callback changed the entities: what is left of this pass may be gone."""
        return self._plan is not plan

    def _run_ready(self, plan: _Plan, ws) -> None:
        counts = self.counts
        ready = ws.get_ready_entities("guard_condition")
        if ready:
            for h, p, gc in plan.guards:
                if p in ready and gc is not self._guard and gc is not self._sigint_gc \
                        and gc.callback is not None:
                    counts["guard"] += 1
                    self._dispatch(gc.callback())
                    if self._stale(plan):
                        return
        ready = ws.get_ready_entities("timer")
        if ready:
            for h, p, tmr in plan.timers:
                if p in ready:
                    try:
                        with h:
                            if not h.is_timer_ready():  # rcl quirk: cancelled timers
                                continue
                            h.call_timer()
                    except InvalidHandle:
                        continue
                    counts["timer"] += 1
                    self._dispatch(tmr.callback())
                    if self._stale(plan):
                        return
        ready = ws.get_ready_entities("subscription")
        if ready:
            for h, p, sub in plan.subscriptions:
                if p in ready:
                    self._drain(h, sub, plan)
                    if self._stale(plan):
                        return
        ready = ws.get_ready_entities("service")
        if ready:
            for h, p, srv in plan.services:
                if p in ready:
                    self._serve(h, srv)
                    if self._stale(plan):
                        return
        ready = ws.get_ready_entities("client")
        if ready:
            for h, p, cli in plan.clients:
                if p in ready:
                    self._take_response(h, cli)
        for w in plan.waitables:
            if w.is_ready(ws):
                counts["waitable"] += 1
                for future in w._futures:
                    future._set_executor(self)
                self._dispatch(w.execute(w.take_data()))
                if self._stale(plan):
                    return

    def _dispatch(self, result: Any) -> None:
        """A coroutine returned by a callback runs as a task (it may await futures)."""
        if _is_coroutine(result):
            self.create_task(result)

    def _drain(self, handle, sub, plan: _Plan) -> None:
        """Take and deliver what a ready subscription holds, up to :attr:`MAX_TAKE`
        messages (a burst after a stall is taken in one pass, not one per wait)."""
        only_msg = sub._callback_type is sub.CallbackType.MessageOnly
        for _ in range(self.MAX_TAKE):
            try:
                taken = _take(sub, handle)
            except InvalidHandle:
                return
            if taken is None:
                return
            self.counts["subscription"] += 1
            self._dispatch(sub.callback(taken[0]) if only_msg else sub.callback(*taken))
            if self._stale(plan):
                return

    def _serve(self, handle, srv) -> None:
        try:
            with handle:
                request, header = handle.service_take_request(srv.srv_type.Request)
        except InvalidHandle:
            return
        if header is None:
            return
        self.counts["service"] += 1
        response = srv.callback(request, srv.srv_type.Response())
        if _is_coroutine(response):
            async def respond(coro=response):
                srv.send_response(await coro, header)
            self.create_task(respond)
        else:
            srv.send_response(response, header)

    def _take_response(self, handle, client) -> None:
        try:
            with handle:
                header, response = handle.take_response(client.srv_type.Response)
        except InvalidHandle:
            return
        if header is None:
            return
        self.counts["client"] += 1
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:  # the request was cancelled
            return
        future._set_executor(self)
        future.set_result(response)

    def _run_tasks(self) -> None:
        """Run the tasks that can make progress; a task that raised raises here."""
        if not self._tasks:
            return
        with self._tasks_lock:
            tasks = list(self._tasks)
        failed = None
        for task, _, _ in tasks:
            if not task.done() and not task.executing():
                self.counts["task"] += 1
                task()
                if task.done() and task.exception() is not None and failed is None:
                    failed = task.exception()
        with self._tasks_lock:
            self._tasks = [t for t in self._tasks if not t[0].done()]
        if failed is not None:
            raise failed


#: rmw_fastrtps hands every sample to one asynchronous thread per process by default; under
#: CPU contention that thread fell seconds behind (with the recorder in its own process the
#: emulator received 27 % of the setpoints, 2-4 s gaps); synchronous publishing writes in the
#: publishing thread: every sample arrived (docs/realtime.md).  A user's own setting wins.
MIDDLEWARE_ENV = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"}


#: Priority (1-99) of the thread that spins a node's executor under ``SCHED_FIFO``, set by
#: ``STEWART_RT_PRIORITY``; 0 leaves it under the normal policy.  40: above every normal
#: thread and the kernel's own housekeeping threads, below the interrupt threads of a
#: PREEMPT_RT kernel (50), as ros2_control's controller manager does.
RT_PRIORITY_ENV = "STEWART_RT_PRIORITY"
DEFAULT_RT_PRIORITY = 40


def rt_priority() -> int:
    """The priority :func:`realtime_scheduling` asks for (``STEWART_RT_PRIORITY``)."""
    from stewart_emulator.errors import ConfigError

    value = os.environ.get(RT_PRIORITY_ENV, str(DEFAULT_RT_PRIORITY)).strip()
    try:
        prio = int(value)
    except ValueError:
        prio = -1
    if not 0 <= prio <= 99:
        raise ConfigError(f"{RT_PRIORITY_ENV}={value!r}: an integer 0-99")
    return prio


@contextlib.contextmanager
def realtime_scheduling(priority: int | None = None) -> Iterator[str]:
    """Run the calling thread -- the one that spins the executor -- under ``SCHED_FIFO`` at
    ``priority`` (default :func:`rt_priority`) while the block runs, then restore its policy;
    yields one line saying what it got, for the node's start log.

    Under the normal policy the kernel may leave a woken tick waiting behind a housekeeping
    thread: on the 2-core VM ``kdamond`` (the kernel's memory-access monitor) runs 2-5 ms
    every 0.51 s on one core, and a node whose thread sat on that core started those ticks
    3-4 ms late (``perf sched timehist``: 2.5 ms scheduling delay behind ``kdamond.0``), about
    0.5 % of its ticks late alone.  A real-time thread is not kept waiting.  Only the
    spinning thread is raised: DDS's own threads, the bag's flusher and the rest keep the
    normal policy.  Without the privilege (``CAP_SYS_NICE`` or an ``rtprio`` limit, see
    docs/realtime.md) the thread keeps the normal policy and the line says so.
    """
    prio = rt_priority() if priority is None else int(priority)
    sched = getattr(os, "sched_setscheduler", None)
    if prio <= 0 or sched is None:
        yield "normal scheduling (real-time priority off)" if prio <= 0 else \
            "normal scheduling (no SCHED_FIFO on this system)"
        return
    tid = threading.get_native_id()
    try:
        before = os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority
        sched(tid, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, ValueError) as exc:
        yield (f"normal scheduling (SCHED_FIFO {prio} refused: {exc.strerror or exc}; grant "
               f"it with CAP_SYS_NICE or an rtprio limit, or set {RT_PRIORITY_ENV}=0)")
        return
    try:
        yield f"SCHED_FIFO priority {prio}"
    finally:
        try:
            sched(tid, before[0], os.sched_param(before[1]))
        except OSError:
            pass


def configure_middleware() -> None:
    """Set :data:`MIDDLEWARE_ENV` (unless already set): call before ``rclpy.init``."""
    for key, value in MIDDLEWARE_ENV.items():
        os.environ.setdefault(key, value)


#: What :class:`LeanExecutor` uses of rclpy beyond its public API, as ``(where, names)``:
#: ``where`` a dotted path (a module, then attributes), ``names`` attributes it must have.
#: An attribute counts as there when the class has it or one of its functions (``__init__``,
#: a property) names it, as for those set on the instance.  :func:`lean_executor_problems`
#: walks this list (a test adds a name that is not there, to see the fallback).
_IMPL = "rclpy.impl.implementation_singleton.rclpy_implementation"
LEAN_REQUIREMENTS: list[tuple[str, tuple[str, ...]]] = [
    (_IMPL, ("WaitSet", "Timer", "Subscription", "Service", "Client", "GuardCondition")),
    (f"{_IMPL}.WaitSet", ("clear_entities", "add_subscription", "add_timer", "add_service",
                          "add_client", "add_guard_condition", "wait",
                          "get_ready_entities")),
    (f"{_IMPL}.Timer", ("is_timer_ready", "call_timer", "pointer")),
    (f"{_IMPL}.Subscription", ("take_message", "pointer")),
    (f"{_IMPL}.Service", ("service_take_request", "pointer")),
    (f"{_IMPL}.Client", ("take_response", "pointer")),
    (f"{_IMPL}.GuardCondition", ("pointer",)),
    ("rclpy.executors.Executor", ("_guard", "_sigint_gc", "_tasks", "_tasks_lock",
                                  "_is_shutdown", "_context", "wake", "get_nodes",
                                  "create_task")),
    ("rclpy.subscription.Subscription", ("_callback_type", "CallbackType", "msg_type", "raw",
                                         "callback", "callback_group", "handle")),
    ("rclpy.subscription.Subscription.CallbackType", ("MessageOnly",)),
    ("rclpy.timer.Timer", ("handle", "callback")),
    ("rclpy.service.Service", ("handle", "srv_type", "callback", "send_response")),
    ("rclpy.client.Client", ("handle", "srv_type", "get_pending_request")),
    ("rclpy.guard_condition.GuardCondition", ("handle", "callback")),
    ("rclpy.waitable.Waitable", ("_futures", "get_num_entities", "add_to_wait_set",
                                 "is_ready", "take_data", "execute")),
    ("rclpy.waitable.NumberOfEntities", ("num_subscriptions", "num_guard_conditions",
                                         "num_timers", "num_clients", "num_services",
                                         "num_events")),
    ("rclpy.task.Future", ("_set_executor",)),
    ("rclpy.task.Task", ("executing",)),
    ("rclpy.context.Context", ("handle", "ok")),
    ("rclpy.node.Node", ("subscriptions", "timers", "services", "clients", "guards",
                         "waitables")),
]

_log = logging.getLogger(__name__)
_lean_lock = threading.Lock()
#: What the first :func:`make_executor` of kind ``lean`` found (None: not checked yet).
_lean_checked: list[str] | None = None


def _resolve(path: str) -> Any:
    """The object at a dotted ``path``: the longest importable module, then attributes."""
    import importlib

    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for part in parts[i:]:
            obj = getattr(obj, part)
        return obj
    raise ImportError(path)


def _codes(code) -> Iterator:
    yield code
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            yield from _codes(const)


def _has(obj: Any, name: str) -> bool:
    """``obj`` has ``name``, or (a class) one of its functions or properties names it."""
    if hasattr(obj, name):
        return True
    for klass in getattr(obj, "__mro__", ())[:-1]:  # object names nothing of ours
        for value in vars(klass).values():
            funcs = (value.fget, value.fset) if isinstance(value, property) else \
                (getattr(value, "__func__", value),)
            for func in funcs:
                code = getattr(func, "__code__", None)
                if code is not None and any(name in c.co_names for c in _codes(code)):
                    return True
    return False


def _probe_wait_set(context) -> list[str]:
    """On ``context`` (initialised): a wait set with one triggered guard condition, waited
    with timeout 0, must name its pointer among the ready ones, as :class:`LeanExecutor`
    reads them."""
    from rclpy.guard_condition import GuardCondition

    try:
        gc = GuardCondition(None, None, context=context)
    except Exception as exc:  # noqa: BLE001  (whatever rclpy raises: reported)
        return [f"a guard condition on the context failed: {type(exc).__name__}: {exc}"]
    try:
        ws = _rclpy.WaitSet(0, 1, 0, 0, 0, 0, context.handle)
        gc.trigger()
        ws.clear_entities()
        ws.add_guard_condition(gc.handle)
        ws.wait(0)
        for kind in ("timer", "subscription", "service", "client"):
            ws.get_ready_entities(kind)
        if gc.handle.pointer not in ws.get_ready_entities("guard_condition"):
            return ["a triggered guard condition is not among the wait set's ready entities"]
    except Exception as exc:  # noqa: BLE001
        return [f"the wait-set probe failed: {type(exc).__name__}: {exc}"]
    finally:
        gc.destroy()
    return []


def lean_executor_problems(context=None) -> list[str]:
    """What :class:`LeanExecutor` needs of rclpy's internals and this rclpy lacks (empty: all
    there): the attributes of :data:`LEAN_REQUIREMENTS`, then, given an initialised
    ``context``, one wait on a wait set of its own (:func:`_probe_wait_set`)."""
    problems = []
    for where, names in LEAN_REQUIREMENTS:
        try:
            obj = _resolve(where)
        except (ImportError, AttributeError):
            problems.append(f"{where} is missing")
            continue
        problems += [f"{where}.{name} is missing" for name in names if not _has(obj, name)]
    if not problems and context is not None and context.ok():
        problems += _probe_wait_set(context)
    return problems


def _lean_usable(context) -> bool:
    """:func:`lean_executor_problems` once per process (on the first context); the first
    time it finds any, one warning."""
    global _lean_checked
    with _lean_lock:
        if _lean_checked is None:
            _lean_checked = lean_executor_problems(context)
            if _lean_checked:
                _log.warning(
                    "stewart_emulator: the lean executor cannot run on this rclpy (%s%s): "
                    "falling back to rclpy's SingleThreadedExecutor",
                    _lean_checked[0], f"; {len(_lean_checked) - 1} more problem(s)"
                    if len(_lean_checked) > 1 else "")
        return not _lean_checked


def executor_kind() -> str:
    """The executor named by ``STEWART_EXECUTOR`` (default ``lean``)."""
    kind = os.environ.get("STEWART_EXECUTOR", "lean")
    return kind if kind in EXECUTOR_KINDS else "lean"


def make_executor(context, kind: str | None = None) -> Executor:
    """An executor on ``context``: :class:`LeanExecutor` unless ``kind`` (or
    ``STEWART_EXECUTOR``) names one of rclpy's (``single``, ``events``), or this rclpy lacks
    what the lean one uses (:func:`lean_executor_problems`, checked once per process): then
    rclpy's ``SingleThreadedExecutor``, after one warning."""
    kind = kind or executor_kind()
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single" or not _lean_usable(context):
        return SingleThreadedExecutor(context=context)
    return LeanExecutor(context=context)


@contextlib.contextmanager
def ros_context(domain_id: int | None = None, kind: str | None = None) -> Iterator[tuple]:
    """An initialised rclpy context of its own and an executor on it: yields
    ``(context, executor, add)``, where ``add(node)`` adds a node and returns it.  On exit
    every added node is closed (if it has ``close()``), removed and destroyed, and the
    context shut down, so several pipelines can run one after another in one process.
    ``domain_id`` defaults to ``ROS_DOMAIN_ID``; ``kind`` to :func:`executor_kind`.
    """
    import rclpy

    from stewart_emulator.ros.domain import check_domain_id, environment_domain_id

    # refused here with one line (Fast DDS would refuse the participant: no report)
    domain_id = environment_domain_id() if domain_id is None else check_domain_id(domain_id)
    configure_middleware()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    ex = make_executor(ctx, kind)
    nodes = []

    def add(node):
        nodes.append(node)
        ex.add_node(node)
        return node

    try:
        yield ctx, ex, add
    finally:
        for n in nodes:
            close = getattr(n, "close", None)
            if callable(close):
                close()
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
