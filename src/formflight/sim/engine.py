"""The fixed-step engine: packs scenarios, runs the compiled closed loop, returns results.

``simulate(scenario)`` runs one scenario; ``simulate_batch(scenarios)`` runs many
scenarios of the same shape (same vehicles, formation topology and engine
settings; parameters, gains, initial states, references and disturbances may
differ) together on a batch axis, threads over runs. A single formation run with
followers is split by formation level instead: a follower reads nothing of its leader
but six leader-facing states, which the leader's kernel call writes to a tape at every
step and RK4 stage, so the levels run on their own threads, pipelined chunk by chunk,
with every value bit-for-bit what the whole loop computes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

from ..control.gains import ControllerKind
from ..core.errors import ConfigError
from . import layout as L
from . import loader
from .bundles import Inputs, Recording, RunState, Schedule, Scratch, Split
from .config import Integrator, Plant, Scenario, resolved_config
from .memory import MAX_MEMORY_ENV, MEMORY_FRACTION, check_size, memory_limit, parse_size, recording_bytes  # noqa: F401
from .packing import Packed, pack
from .result import STATE_NAMES, STATUS_TEXT, BatchResult, SimResult, online_summary
from .threads import run_on_daemons

#: Recordings larger than this (bytes) are first touched by a second thread (see :class:`_FirstTouch`).
FIRST_TOUCH_MIN_BYTES = 32 * 2**20


class _FirstTouch:
    """Touch the pages of the recordings' later records in a second thread while the kernel
    computes the first quarter of the run on the calling thread.

    A fresh recording is backed by memory only when first written, which can cost up to a
    quarter of a formation run (docs/performance.md, "first touch"); here it overlaps the
    computation. The thread writes NaN to
    one value per 4 KiB of records ``r0`` onwards only; the kernel's first chunk writes
    records before ``r0`` only, and the thread is joined before any later chunk runs, so
    the two never write the same value. numpy releases the GIL for the assignment.
    """

    def __init__(self, arrays: tuple[np.ndarray, ...], r0: int) -> None:
        import threading

        self.r0 = r0
        self.thread = threading.Thread(target=self._touch, args=(arrays,), daemon=True)
        self.thread.start()

    def _touch(self, arrays: tuple[np.ndarray, ...]) -> None:
        for a in arrays:
            a[..., self.r0::512] = np.nan

    def join(self) -> None:
        self.thread.join()


def simulate_batch(scenarios: Sequence[Scenario], *, progress: Callable[[float], None] | None = None,
                   chunk_steps: int | None = None, threads: int | None = None,
                   lanes: bool | None = None) -> BatchResult:
    """Run scenarios of one shape together and return one :class:`SimResult` per scenario.

    Parameters
    ----------
    scenarios : sequence of Scenario
    progress : callable, optional
        Called with the completed fraction (0-1) after each chunk of steps.
    chunk_steps : int, optional
        Steps per kernel call (default: all at once, or about 1/50 of the run with ``progress``).
    threads : int, optional
        Threads to spread the runs over (default: the CPU count, or ``NUMBA_NUM_THREADS`` where
        set lower); each takes one contiguous range of runs.
        A batch runs its runs on them. A single run with followers is split by formation
        level (see :func:`formation_levels`): the leaders first, then their followers on
        up to ``threads`` threads, with the same result to the last bit. 1 runs everything
        on the calling thread, as the whole loop.
    lanes : bool, optional
        Advance a batch's runs :data:`formflight.sim.layout.LANES` at a time in SIMD lanes
        (:mod:`formflight.sim.lanes`; the same closed loop to round-off, see there). Default: where
        the batch qualifies (:func:`lanes_unfit`: one NSTSTSM vehicle per run, no
        bands, the linear command filter) and has at least ``LANES`` runs. ``False``: the scalar
        kernel; ``True``: the lanes, or a ConfigError saying why the batch does not qualify.
    """
    if any(v.plant is Plant.RIGID_BODY for s in scenarios for v in s.vehicles):  # sampled control, own loop
        from .flight import simulate_flight

        runs = []
        for k, s in enumerate(scenarios):
            runs.append(simulate_flight(s))
            if progress is not None:
                progress((k + 1) / len(scenarios))
        return BatchResult(runs, kernel="flight")
    for s in scenarios:
        for v in s.vehicles:
            if v.controller.kind is ControllerKind.GEOMETRIC:
                raise ConfigError(f"vehicle.{v.name}.plant", v.plant.value, "'rigid-body' for the geometric "
                                  "controller (it works on the attitude as a rotation, which the paper's plant "
                                  "does not carry)")
    packed = pack(scenarios)
    s0 = scenarios[0]
    check_size(len(scenarios), len(s0.vehicles), s0.sim)  # before the recordings are allocated
    sim = s0.sim
    n = sim.n_steps
    nrec = n // sim.record_every + 1
    nb, nv = packed.x0.shape[:2]
    if chunk_steps is None:
        chunk_steps = max(1, n // 50) if progress is not None else n
    rec_state = np.empty((nb, nv, L.NS, nrec))
    rec_aux = np.empty((nb, nv, L.NA, nrec))
    # a split run's threads are Python threads (the kernel releases the GIL): an explicit count is taken as given
    n_threads = _thread_count(threads)
    levels = formation_levels(packed.ci)
    # consensus followers read neighbours of any level: one thread runs them all
    consensus = bool(np.any(packed.ci[:, L.I_FLAW] == 1))
    split = nb == 1 and n_threads > 1 and len(split_groups(levels, n_threads)) > 1 and not consensus
    use_lanes = _use_lanes(packed, lanes)  # (a split run has several vehicles: never on the lanes)
    done = None
    if split:
        done = _run_split(packed, sim, rec_state, rec_aux, levels, n_threads, chunk_steps, progress)
    if done is None:  # a batch, one thread, no level to share out, or a split run that diverged
        done = _run_whole(packed, sim, rec_state, rec_aux, chunk_steps, progress, threads, use_lanes)
    status, summ = done
    time = np.arange(nrec) * sim.dt * sim.record_every
    runs = []
    for b, s in enumerate(scenarios):
        st = status[b]
        code = int(st[0])
        message, t_div = "ok", None
        if code != L.S_OK:
            last = (int(st[1]) - 1) // sim.record_every  # the last row recorded before the failed step
            rec_state[b, :, :, last + 1:] = np.nan
            rec_aux[b, :, :, last + 1:] = np.nan
            t_div = float(st[1] * sim.dt)
            message = (f"{STATUS_TEXT[code]} at t = {t_div:.6g} s (step {int(st[1])}, dt = {sim.dt:g} s): "
                       f"vehicle {s.vehicles[int(st[2])].name!r}, state {STATE_NAMES[int(st[3])]}")
        runs.append(SimResult(time=time, vehicles=tuple(v.name for v in s.vehicles), state=rec_state[b].transpose(2, 0, 1),
                              aux=rec_aux[b].transpose(2, 0, 1), config=resolved_config(s), seed=s.seed,
                              status="ok" if code == L.S_OK else STATUS_TEXT[code], message=message,
                              arm_lengths=packed.pp[b, :, L.P_L].copy(), diverged_at=t_div,
                              summary=online_summary(s, summ[b], t_div)))
    return BatchResult(runs, kernel="lanes" if use_lanes else "scalar")


def formation_levels(ci: np.ndarray) -> list[list[int]]:
    """Vehicle indices by formation level: roots (no leader) first, then their followers, and so on.

    A follower reads only its leader's leader-facing states
    (:data:`formflight.sim.layout.TAPE_STATES`), so the vehicles of one level are independent
    once the level above has run.
    """
    leader = [int(j) for j in ci[:, L.I_LEADER]]
    depth = [-1] * len(leader)
    for i in range(len(leader)):
        chain = []
        j = i
        while j >= 0 and depth[j] < 0:
            chain.append(j)
            j = leader[j]
        d = -1 if j < 0 else depth[j]
        for v in reversed(chain):
            d += 1
            depth[v] = d
    return [[i for i in range(len(leader)) if depth[i] == d] for d in range(max(depth) + 1)]


def lanes_unfit(packed: Packed) -> str:
    """Why a batch cannot run on the lanes of :mod:`formflight.sim.lanes` ('' when it can).

    The lanes hold one vehicle without a leader per run, the NSTSTSM law without boundary
    bands, the linear command filter, and ``p1 <= 15`` (the pow-free sign test of z'); every
    other batch runs on the scalar kernel.
    """
    ci, g = packed.ci, packed.g
    if ci.shape[0] != 1:
        return f"{ci.shape[0]} vehicles per run (the lanes hold one)"
    if packed.law is not None:
        return f"the registered law {packed.law.name!r} (the lanes hold NSTSTSM)"
    if ci[0, L.I_KIND] != L.K_NSTSTSM:
        kind = next(k.value for k in ControllerKind if k.code == ci[0, L.I_KIND])
        return f"the {kind} law (the lanes hold NSTSTSM)"
    if ci[0, L.I_FILT] != L.F_LINEAR:
        return "the Levant command filter (the lanes hold the linear one)"
    if np.any(packed.ref[..., L.R_SZ] != 0.0):
        return "a reference with a step (the lanes hold smooth references)"
    if np.any(g[:, :, L.G_AW] > 0.0):
        return "the anti-windup (the lanes hold the law as written)"
    if np.any(np.isfinite(g[:, :, L.G_FMAX])):
        return "rotor limits (the lanes hold the bounds of each input only)"
    if np.any(g[:, :, L.G_BE:L.G_BE + 6] != 0.0) or np.any(g[:, :, L.G_BS:L.G_BS + 6] != 0.0):
        return "boundary bands (the lanes hold the law as written)"
    p, q = g[:, 0, L.G_P], g[:, 0, L.G_Q]
    if not np.all((q > 0.0) & (q < p) & (p <= 15.0)):
        return "p1 > 15 (the lanes hold p1 <= 15)"
    return ""


def _use_lanes(packed: Packed, lanes: bool | None) -> bool:
    """Whether a batch runs on the lanes (see :func:`simulate_batch`)."""
    if lanes is False:
        return False
    why = lanes_unfit(packed)
    if lanes is None:
        return not why and packed.x0.shape[0] >= L.LANES
    if why:
        raise ConfigError("lanes", True, f"a batch the lanes can hold; this one has {why}")
    return True


#: A split run keeps one group per level and thread up to this many groups per thread; a deeper
#: formation is cut into one group per thread instead (docs/performance.md, "many vehicles").
MAX_LEVEL_GROUPS_PER_THREAD = 2


def split_groups(levels: list[list[int]], n_threads: int) -> list[list[int]]:
    """The vehicles of a split formation run, group by group, each group's leaders in it or in a group
    before it: the vehicles of each level shared out over the threads (a shallow formation), or, where
    that makes more than :data:`MAX_LEVEL_GROUPS_PER_THREAD` groups a thread, the vehicles in level order
    cut into ``n_threads`` contiguous groups of nearly equal size (a deep one: every group's kernel call
    passes over every vehicle, so that each group costs a pass whatever its size)."""
    by_level = [lv[g::n_threads] for lv in levels for g in range(min(n_threads, len(lv)))]
    if len(by_level) <= MAX_LEVEL_GROUPS_PER_THREAD * n_threads:
        return by_level
    order = [i for lv in levels for i in lv]
    cuts = [len(order) * k // n_threads for k in range(n_threads + 1)]
    return [order[cuts[k]:cuts[k + 1]] for k in range(n_threads) if cuts[k + 1] > cuts[k]]


def _thread_count(threads: int | None) -> int:
    """Threads a run or batch uses: ``threads``, or by default the CPU count (``NUMBA_NUM_THREADS``
    where set lower)."""
    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ConfigError("threads", threads, "an integer >= 1 (or None: the CPU count)")
        return int(threads)
    n = os.cpu_count() or 1
    env = os.environ.get("NUMBA_NUM_THREADS", "")
    return max(1, min(n, int(env))) if env.isdigit() else n


def _initial(packed: Packed) -> RunState:
    """Fresh state, held outputs, status and online summary for every run of ``packed`` (a run axis first)."""
    nb, nv = packed.x0.shape[:2]
    summ = np.zeros((nb, nv, L.NM))
    summ[:, :, L.M_TOUT:L.M_TOUT + 3] = -1.0
    return RunState(packed.x0.copy(), np.zeros((nb, nv, L.NH)), np.zeros((nb, 4), dtype=np.int64), summ)


def _no_tape(active: np.ndarray) -> Split:
    """The split of a call that simulates every vehicle: all R_RUN, no tape."""
    nv = active.shape[0]
    return Split(active, np.full(nv, L.R_RUN, dtype=np.int64), np.full(nv, -1, dtype=np.int64),
                 np.zeros((0, 4, 0, L.NT)))


def _inputs(packed: Packed) -> Inputs:
    """The batch's inputs as the kernel's bundle (a run axis first on the per-run arrays)."""
    return Inputs(packed.pp, packed.mp, packed.ci, packed.g, packed.ref, packed.dist, packed.dsamp)


def _run_inputs(packed: Packed, b: int) -> Inputs:
    """Run b's inputs."""
    return Inputs(packed.pp[b], packed.mp[b], packed.ci, packed.g[b], packed.ref[b], packed.dist[b], packed.dsamp)


def _schedule(sim, k0: int, k1: int) -> Schedule:
    """Steps k0 to k1 of a run with the engine settings ``sim``, typed as the kernel takes them."""
    return Schedule(float(sim.dt), int(k0), int(k1), int(sim.n_steps), int(sim.control_every), int(sim.record_every),
                    _method_code(sim), float(sim.divergence_bound), float(sim.summary_band), float(sim.steady_start))


def _row(bundle, b: int):
    """Run b's arrays of a bundle whose arrays all have a run axis first."""
    return type(bundle)(*(a[b] for a in bundle))


def _active_states(ci: np.ndarray, law=None) -> np.ndarray:
    """How many states each vehicle integrates: leaders none of the formation states, followers those
    of the planar law and, where it is on, of the altitude channel (``ALT``); every vehicle all of them
    where a registered law keeps a second state (``ZJ``, after them)."""
    if law is not None and law.states > 1:
        return np.full(ci.shape[0], L.NS, dtype=np.int64)
    follower = np.where(ci[:, L.I_ALT] == 1, L.ALT + 5, L.ALT)
    return np.where(ci[:, L.I_LEADER] >= 0, follower, L.POSE).astype(np.int64)


def _method_code(sim) -> int:
    """The kernel's integrator code: 0 RK4, 1 explicit Euler."""
    return 0 if sim.integrator is Integrator.RK4 else 1


def _scratch(nb: int, nv: int, nrec: int) -> Scratch:
    """Per-run scratch arrays of the kernel (allocated once per batch, outside the kernel)."""
    ns = min(L.STAGE_RECORDS, nrec)
    return Scratch(np.empty((nb, L.NWK)), np.zeros((nb, nv, L.NA)), np.empty((nb, nv, L.NH)),
                   np.zeros((nb, 4, nv, L.NS)), np.zeros((nb, nv, L.NS)), np.zeros((nb, 3, nv, 6)),
                   np.zeros((nb, 3, nv, L.NREF)), np.empty((nb, ns, nv, L.NS)), np.empty((nb, ns, nv, L.NA)))


def _advance_run(b: int, packed: Packed, sim, k0: int, k1: int, state: RunState, recording: Recording,
                 scratch: Scratch, split: Split) -> None:
    """One :func:`formflight.sim.kernel.run_one` call for run ``b`` of ``packed``, steps k0 to k1, on the
    calling thread (``state`` ... ``scratch``: that run's arrays)."""
    if packed.law is not None:  # numba's JIT, handed the registered law's compiled functions
        loader.law_entries().run_one(packed.law.compiled(), state, _run_inputs(packed, b), _schedule(sim, k0, k1),
                                     recording, scratch, split)
        return
    run_one = loader.kernel().run_one  # the ahead-of-time module's, or numba's JIT (see formflight.sim.loader)
    run_one(state, _run_inputs(packed, b), _schedule(sim, k0, k1), recording, scratch, split)


def _run_whole(packed: Packed, sim, rec_state, rec_aux, chunk_steps, progress, threads, use_lanes=False):
    """Every run with all its vehicles in one kernel call per chunk: runs over threads for a batch
    (``use_lanes``: each thread's runs several at a time, :mod:`formflight.sim.lanes`)."""
    import functools

    n = sim.n_steps
    nrec = rec_state.shape[-1]
    nb, nv = packed.x0.shape[:2]
    state = _initial(packed)
    status, summ = state.status, state.summary
    recording = Recording(rec_state, rec_aux)
    scratch = None if use_lanes else _scratch(nb, nv, nrec)  # the lanes allocate their own scratch
    split = _no_tape(_active_states(packed.ci, packed.law))
    inputs = _inputs(packed)
    calling_thread = (nb == 1 or threads == 1) and not use_lanes  # no thread pool to compile or start
    touch = None
    k_touch = n // 4  # the first chunk ends here when a second thread touches the later records
    if (calling_thread and (os.cpu_count() or 1) > 1 and k_touch > 0
            and rec_state.nbytes + rec_aux.nbytes > FIRST_TOUCH_MIN_BYTES):
        touch = _FirstTouch((rec_state, rec_aux), -(-k_touch // sim.record_every))
    n_threads = 1 if calling_thread else min(nb, _thread_count(threads))
    cuts = [nb * j // n_threads for j in range(n_threads + 1)]  # each thread one contiguous range of runs
    if use_lanes:  # whole groups of lanes to each thread
        groups = -(-nb // L.LANES)
        n_threads = min(n_threads, groups)
        cuts = [min(nb, L.LANES * (groups * j // n_threads)) for j in range(n_threads + 1)]

    def advance_range(b0: int, b1: int, k0: int, k1: int) -> None:
        if packed.law is not None:
            loader.law_entries().run_range(packed.law.compiled(), b0, b1, state, inputs, _schedule(sim, k0, k1),
                                           recording, scratch, split)
            return
        k = loader.kernel()
        if use_lanes:
            k.run_range_lanes(b0, b1, state, inputs, _schedule(sim, k0, k1), recording)
        else:
            k.run_range(b0, b1, state, inputs, _schedule(sim, k0, k1), recording, scratch, split)

    try:
        k0 = 0
        while True:
            k1 = min(n, k0 + chunk_steps)
            if touch is not None:
                if k0 < k_touch:
                    k1 = min(k1, k_touch)  # records from touch.r0 on belong to later chunks
                else:
                    touch.join()
                    touch = None
            if calling_thread:
                for b in range(nb):
                    if status[b, 0] == L.S_OK:
                        _advance_run(b, packed, sim, k0, k1, _row(state, b), _row(recording, b), _row(scratch, b),
                                     split)
            else:
                run_on_daemons([functools.partial(advance_range, cuts[j], cuts[j + 1], k0, k1)
                                for j in range(n_threads)])
            if progress is not None:
                progress(k1 / n)
            if k1 >= n or np.all(status[:, 0] != L.S_OK):
                break
            k0 = k1
    finally:
        if touch is not None:
            touch.join()
    return status, summ


#: A split run advances in this many chunks, so that followers run about a chunk behind their leaders.
SPLIT_CHUNKS = 64
#: The tape holds the whole run while that takes at most this many bytes (experiment 2 at
#: dt = 5e-4: 19 MB); beyond, it is a ring of TAPE_CHUNKS chunks, on which a leader's group
#: waits for its followers' groups rather than overwrite rows they have not read (the waits
#: cost time: docs/performance.md, "the tape"), so the ring is kept for long runs and deep formations.
TAPE_BUDGET_BYTES = 64 * 2**20
TAPE_CHUNKS = 4


def _run_split(packed: Packed, sim, rec_state, rec_aux, levels, n_threads, chunk_steps, progress):
    """One formation run split into groups of vehicles by level (see :func:`formation_levels`),
    each level's vehicles shared out over up to ``n_threads`` groups, every group on its own thread.

    A group's kernel call simulates its vehicles (role R_RUN) with their leaders replayed
    (R_REPLAY) from the tape that the groups above write; it has its own state, held
    outputs, status, summary and scratch, and records only its own vehicles' rows. The
    groups advance chunk by chunk, a group's chunk as soon as the groups of its leaders
    have finished theirs: the levels run concurrently, pipelined (the paper's leader and two
    followers: three threads sharing two cores); where the tape is a ring (see
    :data:`TAPE_BUDGET_BYTES`), a group also waits for its followers' groups before it
    overwrites rows they have not read. Returns ``(status, summary)`` of the run,
    or None when a group diverged: the caller then runs the whole loop, so that the status
    names the first state of the whole run to fail (a later level may stop earlier than
    the one above it).
    """
    import threading

    n = sim.n_steps
    nrec = rec_state.shape[-1]
    nv = packed.x0.shape[1]
    ci = packed.ci
    chunk = max(1, min(chunk_steps, -(-n // SPLIT_CHUNKS)))
    member_lists = split_groups(levels, n_threads)
    group_of = np.full(nv, -1)
    for g, members in enumerate(member_lists):
        group_of[members] = g
    # the leaders a group replays from the tape: those another group simulates (the only ones written to it)
    outside = [sorted({int(ci[i, L.I_LEADER]) for i in members if ci[i, L.I_LEADER] >= 0
                       and group_of[ci[i, L.I_LEADER]] != g}) for g, members in enumerate(member_lists)]
    leaders = sorted(set().union(*outside))
    tslot = np.full(nv, -1, dtype=np.int64)
    tslot[leaders] = np.arange(len(leaders))
    row_bytes = 4 * len(leaders) * L.NT * 8
    ring = min(n + 1, max(TAPE_CHUNKS * chunk, TAPE_BUDGET_BYTES // max(row_bytes, 1)))  # the kernel uses row k % ring
    tape = np.empty((ring, 4, len(leaders), L.NT))
    recording = Recording(rec_state[0], rec_aux[0])
    run = _initial(packed)
    status, summ = run.status, run.summary
    full_active = _active_states(ci, packed.law)
    groups = []
    for g, members in enumerate(member_lists):
        role = np.full(nv, L.R_SKIP, dtype=np.int64)
        role[members] = L.R_RUN
        role[outside[g]] = L.R_REPLAY
        active = np.where(role == L.R_RUN, full_active, 0).astype(np.int64)
        groups.append({"members": members, "upstream": sorted({int(group_of[j]) for j in outside[g]}),
                       "state": _row(_initial(packed), 0), "split": Split(active, role, tslot, tape),
                       "scratch": _row(_scratch(1, nv, nrec), 0)})
    for g, gr in enumerate(groups):
        gr["downstream"] = [d for d, other in enumerate(groups) if g in other["upstream"]]
    done = [0] * len(groups)  # steps each group has finished
    failed = []  # a group that diverged, or an exception raised in a group's thread
    cond = threading.Condition()

    def advance(gi: int) -> None:
        gr = groups[gi]
        try:
            for k0 in range(0, n, chunk):
                k1 = min(n, k0 + chunk)
                with cond:
                    # the leaders' rows up to k1 are on the tape, and this chunk's rows (steps up to
                    # k1) overwrite those of steps up to k1 - ring, which the followers have read
                    cond.wait_for(lambda k1=k1: failed or (all(done[u] >= k1 for u in gr["upstream"]) and all(
                        done[d] >= k1 - ring + 1 for d in gr["downstream"])))
                    if failed:
                        return
                _advance_run(0, packed, sim, k0, k1, gr["state"], recording, gr["scratch"], gr["split"])
                with cond:
                    if gr["state"].status[0] != L.S_OK:
                        failed.append(gi)
                    done[gi] = k1
                    cond.notify_all()
        except BaseException as exc:  # surfaced on the calling thread
            with cond:
                failed.append(exc)
                cond.notify_all()

    threads = [threading.Thread(target=advance, args=(gi,), daemon=True) for gi in range(len(groups))]
    for th in threads:
        th.start()
    total = n * nv
    try:
        with cond:  # the calling thread reports progress while the groups run
            while not failed and min(done) < n:
                cond.wait()
                if progress is not None:
                    progress(sum(done[g] * len(gr["members"]) for g, gr in enumerate(groups)) / total)
    except BaseException as exc:  # an interrupt, or the progress callback raised: the groups stop after their chunk
        with cond:
            failed.append(exc)
            cond.notify_all()
        raise
    for th in threads:
        th.join()
    for f in failed:
        if isinstance(f, BaseException):
            raise f
    if failed:
        return None
    for gr in groups:
        summ[0, gr["members"]] = gr["state"].summary[gr["members"]]
    return status, summ


def simulate(scenario: Scenario, *, progress: Callable[[float], None] | None = None,
             threads: int | None = None) -> SimResult:
    """Run one scenario; the result's ``status``/``message`` say whether (and where) it diverged.

    A formation with followers runs its levels on several threads (``threads``, as in
    :func:`simulate_batch`; 1: the calling thread only), with the same result to the last bit.
    """
    return simulate_batch([scenario], progress=progress, threads=threads).runs[0]
