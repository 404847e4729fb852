"""Every numeric default of pwsys, in one place."""

from __future__ import annotations

from dataclasses import dataclass

# -- runs
MAX_SAMPLES = 5e7  # most output samples a run may ask for
CAP_TRANSITIONS = 4096  # transitions the kernel records per call (more: it pauses)
FIRST_CAPACITY = 32  # ... in the first call of a run (its buffers grow from there)
NEWTON_CAPACITY = 512  # ... in a compiled Newton's period maps (more: Newton goes on in Python)
ZENO_WINDOW = 1e-9  # Zeno window over the model's time scale (forcing period, >= 1 s)
MAX_EVENTS = 200_000  # transitions of a run or period map: ~7 s, 0.45 GB of a 1 µs relay
STEP_BUDGET = 200_000  # search steps per kernel call (the wall clock is read between calls)

# -- steady states and sweeps
TOL = 1e-10  # relative periodicity residual |P^n(x) - x| / (1 + |x|)
TOL_FLOOR = 1e-14  # the smallest tol accepted: a period map's rounding is ~1e-15
N_MAX = 8  # largest n of a period-n orbit sought
WARMUP_PERIODS = 2  # forcing periods from the initial state before shooting
MAX_PERIODS = 400  # plain integration when Newton does not converge
MAX_NEWTON = 12  # Newton iterations per attempt
SHORTER = 1e3  # a period-n orbit returning within SHORTER * tol after d periods: try d
NEWTON_GAP = 3e-2  # plain integration: Newton is tried on period-n returns this close
UNIT_MULTIPLIER = 1e-8  # |mu - 1| of a Floquet multiplier taken as +1 (no isolated orbit)
FAR_BEYOND = 1e6  # a fixed point this many times beyond the motion's reach is not an orbit
SWEEP_CHUNK = 32  # points per chunk: fixed, so results do not depend on the worker count
SWEEP_PACK = 1024  # parameter sets of a sweep packed together (whole chunks: ~30 MB)
MAX_SWEEP_POINTS = 1_000_000  # steady states one sweep command may ask for
OTHER_STARTS = 32  # Newton starts tried when the motion from the start does not settle
START_SPREAD = 1.5  # their box: the one the motion visited, widened this many times
RETRY_PERIODS = 50  # plain integration of a sweep's second (backward) try at a point
STEADY_MAX_WALL = 300.0  # wall-clock bound of one steady-state search (s)
POINT_MAX_WALL = 60.0  # wall-clock bound of each sweep point's search (s)

# -- recordings
WEB_VIEWER_PORT = 9090  # `pwsys replay --web`: rerun's default port of its web viewer

# -- linear-theory boundaries
BOUNDARY_SCAN = 400  # scan points before the edges are refined


@dataclass(frozen=True)
class SimOptions:
    """Bounds and tolerances of a run.

    Attributes
    ----------
    max_events : int
        Stop (status ``"max_events"``) after this many transitions.
    max_iterations : int
        Most transitions allowed at one instant (event iteration); more is an
        event loop (status ``"event_loop"``).
    zeno_events : int
        Zeno behaviour is reported when this many consecutive transitions at
        five or more distinct times fall within ``zeno_window`` seconds, or when
        inter-event intervals shrink geometrically.
    zeno_window : float or None
        Default ``1e-9 * max(1 s, the slowest forcing period)``: a time scale of the
        model, the same for a run of any length.
    max_wall : float or None
        Wall-clock bound of the run in seconds (status ``"timeout"``); None: no bound.
    h_max : float or None
        Upper bound of the event-search step (s); by default the step is half a
        radian of each mode's fastest eigenvalue and of the forcing.
    """

    max_events: int = MAX_EVENTS
    max_iterations: int = 32
    zeno_events: int = 20
    zeno_window: float | None = None
    h_max: float | None = None
    max_wall: float | None = 3600.0

    def __post_init__(self) -> None:
        if not (isinstance(self.max_events, int) and self.max_events >= 1):
            raise ValueError(f"max_events must be a positive integer, not {self.max_events!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ValueError("max_iterations must be a positive integer")
        if not (isinstance(self.zeno_events, int) and self.zeno_events >= 5):
            raise ValueError("zeno_events must be an integer of at least 5")
        for name in ("zeno_window", "h_max", "max_wall"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"{name} must be positive (or None), not {v!r}")
