"""What the planner node serves, without ROS: requests in, answers out.

:class:`PlanningService` resolves a request's scene (bundled name, path or YAML
text; cached), domain, goal and start state, plans with a warm :class:`tamp.TampSession` of
that scene and domain (kept across requests), and
turns every bad input into an answer with ``success=False`` and a message naming
the cause -- it never raises for user input, so the node keeps serving.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .. import defaults
from ..checker import check_plan, start_configuration
from ..checker.budget import CheckBudget, CheckStopped
from ..files import FileRefused
from ..planfile.parser import parse_string
from ..planfile.plan import PlanFileError
from ..planfile.start import with_start_header
from ..planfile.writer import dumps
from ..scene import ConfigurationError, SceneError, SceneModel, load_scene, parse_scene_text, resolve_scene
from ..scene.assumed import assumed_world, header_text, read_header
from ..scene.world import WorldError
from ..semantics import RefinementError
from ..tamp import TampOptions, TampSession
from ..task.grounded import TaskError
from ..task.parsing import read_domain_file, resolve_domain
from .guard import RequestGuard, RequestRefused, default_roots
from .requests import CheckAnswer, PlanAnswer, TaskRequest

__all__ = ["CheckAnswer", "PlanAnswer", "PlanningService", "TaskRequest"]


class PlanningService:
    """Serves planning and checking requests for one configured default scene and domain."""

    def __init__(
        self,
        scene: str = defaults.SCENE,
        domain: str = "",
        semantics: str = defaults.SEMANTICS,
        timeout: float = defaults.TIMEOUT,
        seed: int = defaults.SEED,
        options: TampOptions | None = None,
        cache_size: int = 8,
        guard: RequestGuard | None = None,
        allowed_roots: str | Sequence[str] = "",
    ):
        self.default_scene = scene
        self.default_domain = domain
        self.semantics = semantics
        self.default_timeout = timeout
        self.default_seed = seed
        self.options = options or TampOptions()
        self.cache_size = cache_size
        self._scenes: dict[str, SceneModel] = {}
        # warm task-motion sessions: (scene, domain text, domain name) -> session, at most cache_size
        self._sessions: dict[tuple[int, str, str], TampSession] = {}
        self._lock = threading.Lock()
        self._ground_lock = threading.Lock()
        self._grounding: dict[int, tuple] = {}  # precheck: scene -> (scene, checker, semantics, parsed domains)
        if isinstance(allowed_roots, str):
            allowed_roots = [r for r in allowed_roots.split(os.pathsep) if r]
        roots = default_roots() if not allowed_roots else [*default_roots()[:2], *allowed_roots]
        self.guard = guard or RequestGuard(roots, files=self.parameter_files())

    def parameter_files(self) -> list[str]:
        """The files this service's own settings name (requests may name them too)."""
        out = []
        with contextlib.suppress(SceneError):
            out.append(str(resolve_scene(self.default_scene)))
        for p in (self.default_domain, self.semantics):
            if p and os.path.isfile(p):
                out.append(p)
        return out

    # ------------------------------------------------------------------ inputs
    def session(self, scene: SceneModel, domain_text: str | None, domain_name: str) -> TampSession:
        """The warm :class:`TampSession` of a scene and domain (built on first use: checker,
        motion planners, semantics and parsed domain are kept across requests).  Raises what
        building it raises (a bad domain: TaskError; bad semantics: ValueError)."""
        key = (id(scene), domain_text or "", domain_name)
        sess = self._sessions.get(key)
        if sess is None or sess.scene is not scene:
            sess = TampSession(scene, semantics=self.semantics, domain_text=domain_text, domain_filename=domain_name)
            if len(self._sessions) >= self.cache_size:
                self._sessions.pop(next(iter(self._sessions)))
            self._sessions[key] = sess
        return sess

    def scene(self, spec: str) -> SceneModel:
        """A scene from a bundled name, a path or YAML text (cached). Raises SceneError."""
        spec = spec.strip() or self.default_scene
        key = spec if "\n" not in spec else "yaml:" + hashlib.sha256(spec.encode("utf-8", "surrogatepass")).hexdigest()
        with self._lock:
            if key in self._scenes:
                return self._scenes[key]
        if "\n" in spec or spec.lstrip().startswith("{"):
            spec_ = parse_scene_text(spec, filename="<request scene>", base_dir=os.getcwd(), allow=self.guard.allows)
            model = SceneModel.from_spec(spec_)
        else:
            if spec != self.default_scene and not _is_bundled_name(spec):
                try:
                    self.guard.file("scene", spec)
                except RequestRefused as e:
                    raise SceneError(spec, "", e.message) from None
            model = load_scene(spec)
        with self._lock:
            if len(self._scenes) >= self.cache_size:
                self._scenes.pop(next(iter(self._scenes)))
            self._scenes[key] = model
        return model

    def domain_text(self, spec: str) -> tuple[str | None, str]:
        """(domain text or None for the semantics' own, file name for messages)."""
        spec = spec.strip() or self.default_domain
        if not spec:
            return None, "<domain>"
        if spec.startswith("("):
            return spec, "<request domain>"
        path = resolve_domain(spec)
        if spec != self.default_domain and path == spec:  # a path, not a bundled name
            self.guard.file("domain", path)
        return read_domain_file(path), path

    # ------------------------------------------------------------------ planning
    def plan(
        self,
        req: TaskRequest,
        progress: Callable[[str, dict], None] | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> PlanAnswer:
        """Plan ``req``; every failure, from any cause, is an answer with ``success=False``
        (bad input and what the semantics refuse: ``invalid_request``; anything unexpected:
        ``error``, naming the exception), never an exception."""
        t0 = time.perf_counter()

        def fail(status: str, msg: str) -> PlanAnswer:
            return PlanAnswer(False, status, msg, planning_time=time.perf_counter() - t0)

        try:
            return self._plan(req, progress, cancel, t0, fail)
        except RefinementError as e:
            return fail("invalid_request", f"the {self.semantics} semantics cannot plan this request: {e}")
        except RecursionError:
            return fail("invalid_request", "the goal, problem, domain or scene is nested too deeply")
        except Exception as e:  # a bug, or input no check foresaw: this request's answer, not the caller's crash
            return fail("error", f"planning failed: {type(e).__name__}: {e}")

    def precheck(self, req: TaskRequest) -> PlanAnswer | None:
        """The refusal of ``req`` when it can be refused without planning, else None.

        Runs everything :meth:`plan` checks before planning starts (bounds, files, domain,
        scene, start world and state) and grounds the goal or problem against the scene's
        objects and initial state (unknown objects or predicates, what the semantics refuse
        in the start world).  A scene the request brings (a path or YAML text not loaded
        yet) is not loaded here: only the checks before it run, and the rest is left to
        the worker that plans it.  It takes milliseconds, so a caller
        (the planner node) answers bad requests at once instead of queueing them behind
        planning.  An unexpected failure here is not a refusal: the request is then
        planned and answered as usual.
        """
        t0 = time.perf_counter()

        def fail(status: str, msg: str) -> PlanAnswer:
            return PlanAnswer(False, status, msg, planning_time=time.perf_counter() - t0)

        try:
            prep = self._prepare(req, fail, trusted_only=True)
            if prep is None or isinstance(prep, PlanAnswer):
                return prep  # None: the request's own scene, loaded and checked in a worker
            self._ground(req, prep)
        except RefinementError as e:
            return fail("invalid_request", f"the {self.semantics} semantics cannot plan this request: {e}")
        except TaskError as e:
            return fail("invalid_request", str(e))
        except RecursionError:
            return fail("invalid_request", "the goal, problem, domain or scene is nested too deeply")
        except Exception:
            return None  # planning reports it, with its own message
        return None

    def _ground(self, req: TaskRequest, prep: _Prepared) -> None:
        """Ground the request's goal or problem as planning will (TaskError, RefinementError)."""
        from ..checker import Checker
        from ..semantics import World
        from ..semantics.loader import load_semantics
        from ..task.parsing import parse_domain, parse_problem_text
        from ..task.problems import check_problem_against_scene, make_problem

        sc = prep.scene
        with self._ground_lock:  # one checker and semantics per scene, shared by the callers' threads
            key = id(sc)
            if key not in self._grounding or self._grounding[key][0] is not sc:
                if len(self._grounding) >= self.cache_size:
                    self._grounding.pop(next(iter(self._grounding)))
                self._grounding[key] = (sc, Checker(sc), load_semantics(self.semantics, sc), {})
            _, checker, sem, domains = self._grounding[key]
            text = prep.domain_text if prep.domain_text else sem.domain_text()
            dkey = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()
            if dkey not in domains:
                if len(domains) >= self.cache_size:
                    domains.pop(next(iter(domains)))
                domains[dkey] = parse_domain(text, prep.domain_name)
            dom = domains[dkey]
            q0 = start_configuration(sc, prep.start)
            state0 = sc.initial_state if prep.start_state is None else prep.start_state
            world0 = World(sc, checker, q0, state0)
            objects = sem.objects(world0)
            init = sem.initial_state(world0)
            if req.goal.strip():
                make_problem(dom, objects, init, req.goal.strip())
            else:
                prob = parse_problem_text(dom, req.problem.strip(), "<request problem>", objects)
                check_problem_against_scene(prob, objects, init, "<request problem>")

    def trusted_scene(self, spec: str) -> SceneModel | None:
        """The scene of ``spec`` when it may be loaded here without a worker's isolation: the
        default scene, a bundled one, or one already loaded; None for a request's own scene
        file or YAML (loading those runs native code over foreign data, in a worker)."""
        spec = spec.strip() or self.default_scene
        if spec == self.default_scene or _is_bundled_name(spec):
            return self.scene(spec)
        key = spec if "\n" not in spec else "yaml:" + hashlib.sha256(spec.encode("utf-8", "surrogatepass")).hexdigest()
        with self._lock:
            return self._scenes.get(key)

    def _prepare(self, req: TaskRequest, fail, trusted_only: bool = False) -> _Prepared | PlanAnswer | None:
        """What planning ``req`` needs, checked; a failed answer when something is refused.
        ``trusted_only``: None instead of loading a scene the request brings (see :meth:`trusted_scene`)."""
        try:
            self.guard.plan_request(req.domain, req.problem, req.goal, req.scene, dict(req.start), req.timeout)
        except RequestRefused as e:
            return fail("invalid_request", str(e))
        try:
            domain_text, domain_name = self.domain_text(req.domain)
        except (TaskError, RequestRefused, FileRefused) as e:
            return fail("invalid_request", str(e))
        if bool(req.goal.strip()) == bool(req.problem.strip()):
            return fail("invalid_request", "give exactly one of goal (a PDDL formula) or problem (PDDL problem text)")
        try:
            sc = self.trusted_scene(req.scene) if trusted_only else self.scene(req.scene)
        except (SceneError, FileRefused) as e:
            return fail("invalid_request", f"bad scene: {e}")
        if sc is None:
            return None
        start_state = None
        base = None
        wv = 0
        if req.world is not None:
            if req.world.scene and req.world.scene != sc.name:
                return fail(
                    "invalid_request",
                    f"bad start world: it is a world of scene '{req.world.scene}', "
                    f"the request plans on scene '{sc.name}'",
                )
            try:
                base, start_state = req.world.check(sc)
            except WorldError as e:
                return fail("invalid_request", f"bad start world: {e}")
            wv = req.world.version
        try:
            start = sc.q_from_dict(dict(req.start), base=base) if req.start else base
        except (ConfigurationError, ValueError) as e:
            return fail("invalid_request", f"bad start state: {e}")
        return _Prepared(sc, domain_text, domain_name, start, start_state, wv)

    def _plan(self, req: TaskRequest, progress, cancel, t0: float, fail) -> PlanAnswer:
        prep = self._prepare(req, fail)
        if not isinstance(prep, _Prepared):
            return prep
        sc, domain_text, domain_name = prep.scene, prep.domain_text, prep.domain_name
        start, start_state, wv = prep.start, prep.start_state, prep.world_version
        opts = TampOptions(**{**self.options.__dict__})
        opts.timeout = req.timeout if req.timeout > 0 else self.default_timeout
        opts.seed = req.seed if req.seed >= 0 else self.default_seed
        opts.deterministic = bool(opts.deterministic or req.deterministic)

        def prog(kind: str, info: dict) -> None:
            if cancel is not None and cancel():
                raise _Canceled()
            if progress is not None:
                progress(kind, info)

        try:
            deadline = time.monotonic() + opts.timeout
            res = self.session(sc, domain_text, domain_name).solve(
                goal=req.goal.strip() or None,
                problem_text=req.problem.strip() or None,
                start=start,
                start_state=start_state,
                options=opts,
                progress=prog,
                problem_filename="<request problem>",
                deadline=deadline,
            )
        except _Canceled:
            return fail("canceled", "planning was canceled")
        except TaskError as e:
            return fail("invalid_request", str(e))
        except RecursionError:
            return fail("invalid_request", "the goal, problem or domain is nested too deeply")
        except (ValueError, SceneError, ConfigurationError) as e:
            return fail("invalid_request", f"{type(e).__name__}: {e}")
        elapsed = time.perf_counter() - t0
        stats = {k: (f"{v:.4f}" if isinstance(v, float) else str(v)) for k, v in res.stats.to_dict().items()}
        if not res.ok:
            return PlanAnswer(
                False,
                res.status,
                res.message,
                result=res,
                scene=sc,
                planning_time=elapsed,
                statistics=stats,
                world_version=wv,
            )
        where = f"world version {wv}" if wv else "the scene file's start"
        headed = with_start_header(res.plan, sc.joint_names, res.start_q if res.start_q is not None else sc.start_q)
        assumed = assumed_world(sc, res.plan, sc.initial_state if start_state is None else start_state, wv)
        header = (
            f"tmkit plan on scene {sc.name} from {where}: {res.message}; "
            "the first motion is the start configuration\n" + header_text(assumed)
        )
        text = dumps(headed, header=header)
        return PlanAnswer(
            True,
            "success",
            res.message,
            plan_file=text,
            result=res,
            file_plan=headed,
            scene=sc,
            planning_time=elapsed,
            statistics=stats,
            world_version=wv,
            assumed_world=assumed,
            header=header,
        )

    # ------------------------------------------------------------------ checking
    def check(
        self,
        plan_text: str,
        scene: str = "",
        start: Mapping[str, float] | None = None,
        resolution: float = 0.0,
        cancel: Callable[[], bool] | None = None,
    ) -> CheckAnswer:
        """Check a plan; every failure is an answer with ``ok=False``, never an exception.

        The work is bounded (:attr:`RequestLimits.max_plan_ops` ops, :attr:`RequestLimits.max_check_cpu`
        s of this thread's CPU time: an answer naming the limit); ``cancel()`` true stops the
        check at its next op (answered "canceled")."""
        try:
            return self._check(plan_text, scene, start, resolution, cancel)
        except CheckStopped as e:
            return CheckAnswer(False, e.message)
        except RecursionError:
            return CheckAnswer(False, "the plan or scene is nested too deeply")
        except Exception as e:
            return CheckAnswer(False, f"checking failed: {type(e).__name__}: {e}")

    def _check(
        self, plan_text: str, scene: str, start: Mapping[str, float] | None, resolution: float, cancel
    ) -> CheckAnswer:
        try:
            self.guard.text("plan_file", plan_text, self.guard.limits.max_plan_chars)
            self.guard.plan_text_ops(plan_text)
            self.guard.text("scene", scene, self.guard.limits.max_scene_chars)
            self.guard.resolution(resolution)
            self.guard.start(dict(start or {}))
        except RequestRefused as e:
            return CheckAnswer(False, str(e))
        try:
            sc = self.scene(scene)
        except SceneError as e:
            return CheckAnswer(False, f"bad scene: {e}")
        try:
            plan = parse_string(plan_text, filename="<plan_file>")
        except PlanFileError as e:
            return CheckAnswer(False, "; ".join(f"{x.filename}:{x.line}:{x.column}: {x.message}" for x in e.errors[:5]))
        try:
            self.guard.plan_ops(plan)
            self.guard.check_states(plan, resolution if resolution > 0 else defaults.CHECK_RESOLUTION)
        except RequestRefused as e:
            return CheckAnswer(False, str(e))
        budget = CheckBudget(
            self.guard.limits.max_check_cpu, cancel, n_ops=len(plan.ops), canceled_message="the check was canceled"
        )
        try:
            q0 = start_configuration(sc, dict(start)) if start else None
            kw = {"resolution": resolution} if resolution > 0 else {}
            world = read_header(plan_text, filename="<plan_file>")
            report = check_plan(sc, plan, start=q0, world=world, stop=budget, **kw)
        except PlanFileError as e:
            return CheckAnswer(False, f"{e.filename}:{e.line}:{e.column}: {e.message}")
        except (ConfigurationError, ValueError) as e:
            return CheckAnswer(False, str(e))
        return CheckAnswer(report.ok, report.summary(), report)


def _is_bundled_name(spec: str) -> bool:
    from ..scene import bundled_scenes

    stem = spec[:-5] if spec.endswith(".yaml") else spec
    return "/" not in stem and os.sep not in stem and stem in bundled_scenes() and not os.path.exists(spec)


class _Canceled(Exception):
    pass


@dataclass
class _Prepared:
    """A request's inputs, checked (:meth:`PlanningService._prepare`)."""

    scene: SceneModel
    domain_text: str | None
    domain_name: str
    start: Any
    start_state: Any
    world_version: int
