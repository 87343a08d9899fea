"""The simulation loop: a problem, a time stepper, output handlers and stop rules.

In the manner of Dedalus (declare a problem, build a solver, step it, attach
outputs as handlers):

* a *problem* (:class:`capsort.capsule.CapsuleProblem`) declares the state
  (the degree-``p`` coefficients of the membrane nodes) and its right-hand side;
  a scene's ``setup`` builds it once with everything fixed (mesh, operator,
  quadrature data);
* :class:`Simulation` owns the :class:`capsort.stepping.Stepper`; :meth:`step`
  advances one accepted step, :meth:`run` steps until a stop rule fires or
  ``t_end`` is reached;
* *handlers* (:mod:`capsort.handlers`: time series, surface snapshots,
  checkpoints, progress) are told about the start, every accepted step and the
  end; *stop rules* (:mod:`capsort.stop_rules`) end the run with a reason
  (outlet reached, stagnation, steady state) or, for the failure rules (area
  runaway, a node through a wall), reject the state: the run then stops with
  status ``failed`` and the last good state is what every handler holds.

Units are the scene's (lengths ``a``, times ``a/U``; shear: ``1/γ̇``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from .handlers import Handler, Series, Snapshots
from .io.result import RunResult
from .stepping import NumericalTrouble, StepInfo, Stepper
from .stop_rules import StopRule, suspect

__all__ = ["Simulation", "TimeStepping"]

log = logging.getLogger("capsort")


@dataclass
class TimeStepping:
    """How a scene steps in time (see :func:`capsort.stepping.integrate`).

    Attributes
    ----------
    scheme : {"bs23", "rkc2", "rk3", "rk4"}
    t_end : float
        Final time.
    dt : float or None
        First step (adaptive schemes) or the fixed step.
    adaptive : bool
        Error-controlled step.
    atol, rtol : float
        Error allowed per step: ``max |err| <= atol + rtol max |y|`` (units ``a``).
    dt_max : float
        Largest step.
    """

    scheme: str
    t_end: float
    dt: float | None
    adaptive: bool
    atol: float
    rtol: float = 0.0
    dt_max: float = 0.25


class Simulation:
    """One capsule problem stepped in time, with handlers and stop rules attached.

    Parameters
    ----------
    problem : capsort.capsule.CapsuleProblem
        State, right-hand side, diagnostics.
    stepping : TimeStepping
    handlers, stop_rules : sequences, optional
        Attached in order (more with :meth:`add`).
    label : str
        Shown in progress reports.
    setup_s : float
        Wall time the scene's setup took (reported in the summary).
    problem_at : callable ``degree -> problem``, optional
        The scene's problem at another spherical-harmonic degree, its fixed
        parts (mesh, operator) shared (:meth:`change_degree`).

    Attributes
    ----------
    t, state : the current time and state
    info : StepInfo of the last accepted step (None before the first)
    stop_reason : str or None
    status : "running", "done" or "failed"
    message : the failure message, if any
    """

    def __init__(self, problem, stepping: TimeStepping, handlers=(), stop_rules=(),
                 label: str = "run", setup_s: float = 0.0, problem_at=None):
        self.problem = problem
        self.problem_at = problem_at
        self.stepping = stepping
        self.label = label
        self.setup_s = float(setup_s)
        self.handlers: list[Handler] = []
        self.stop_rules: list[StopRule] = []
        self.extra_summary: dict = {}
        for h in handlers:
            self.add(h)
        for r in stop_rules:
            self.add(r)
        self.t0 = 0.0
        self.stepper: Stepper | None = None
        self.info: StepInfo | None = None
        self.stop_reason: str | None = None
        self.status = "running"
        self.message: str | None = None
        self.steps_before = 0
        self.rhs_before = self.rejected_before = 0  # of the steppers before a change of degree
        self.wall_before = 0.0
        self._wall0 = None
        self._start_state = problem.initial_state()
        self._start_t = 0.0
        self._start_dt = stepping.dt
        self._start_memory = None  # the step controller's (a checkpoint's)

    # ------------------------------------------------------------------ set-up
    def add(self, item) -> Simulation:
        """Attach a :class:`Handler` or a :class:`StopRule`; returns the simulation."""
        if isinstance(item, StopRule):
            self.stop_rules.append(item)
        elif isinstance(item, Handler):
            self.handlers.append(item)
        else:
            raise TypeError(f"not a Handler or StopRule: {item!r}")
        return self

    def handler(self, cls):
        """The first attached handler of type ``cls`` (None if there is none)."""
        return next((h for h in self.handlers if isinstance(h, cls)), None)

    def restore(self, checkpoint: dict) -> None:
        """Continue from a checkpoint written by :class:`capsort.handlers.Checkpoints`."""
        self._start_state = np.asarray(checkpoint["state"])
        self._start_t = float(checkpoint["t"])
        self._start_dt = float(checkpoint["dt_next"])
        self._start_memory = checkpoint.get("stepper")
        self.steps_before = int(checkpoint["steps"])
        self.wall_before = float(checkpoint["wall_time_s"])
        degree = int(checkpoint.get("problem", {}).get("degree", self.problem.p))
        if degree != self.problem.p:  # the run had raised its degree
            self.problem = self.problem_at(degree)
        self.problem.restore(checkpoint.get("problem", {}))
        for h in self.handlers:
            if h.name in checkpoint.get("handlers", {}):
                h.restore(checkpoint["handlers"][h.name])

    def _build(self) -> None:
        s, prob = self.stepping, self.problem
        failure_rules = [r for r in self.stop_rules if r.failure]

        def check(t, y):
            surf = prob.surface(y)
            for rule in failure_rules:
                rule.check_state(t, surf)

        self.t0 = self._start_t
        self.stepper = Stepper(
            prob.rhs, self._start_state, self._start_t, method=s.scheme, dt=self._start_dt,
            dt_max=s.dt_max, rtol=s.rtol, atol=s.atol, post_step=prob.post_step,
            check=check, spectral_radius=prob.spectral_radius if s.scheme == "rkc2" else None,
            adaptive=s.adaptive, t_end=s.t_end, multirate=getattr(prob, "multirate", None),
            memory=self._start_memory)

    # ------------------------------------------------------------------ state
    @property
    def t(self) -> float:
        return self.stepper.t if self.stepper is not None else self._start_t

    @property
    def state(self) -> np.ndarray:
        return self.stepper.y if self.stepper is not None else self._start_state

    @property
    def steps(self) -> int:
        """Accepted steps since the start of the run (a resumed run counts on)."""
        return self.steps_before + (self.stepper.steps if self.stepper is not None else 0)

    @property
    def wall_time(self) -> float:
        """Wall time spent stepping so far (s), earlier runs of a resumed case included."""
        run = 0.0 if self._wall0 is None else time.perf_counter() - self._wall0
        return self.wall_before + run

    def surface(self):
        """The capsule surface of the current state."""
        return self.problem.surface(self.state)

    def rate(self) -> np.ndarray:
        """Time derivative of the current state (the velocity the state actually has)."""
        return self.stepper.derivative()

    def retire(self, k: int, **record) -> None:
        """Take capsule ``k`` of a system out of the flow where it stands (it left the
        region of interest); ``record`` (e.g. its ``outlet_dy``) is kept with it."""
        self.problem.retire(k, **record)
        if self.stepper is not None:
            self.stepper.forget()

    def change_degree(self, degree: int) -> None:
        """Go on at another spherical-harmonic degree from the current state.

        The problem is the scene's at ``degree`` (``problem_at``); the state is
        the same surface resampled (its material parametrisation kept: the new
        grid's nodes are the material points at its own reference angles), the
        time, the proposed step and the counters carry on.
        """
        if self.problem_at is None:
            raise ValueError("this simulation's scene cannot change the degree")
        old, stepper = self.problem, self.stepper
        state = old.surface(self.state).upsample(degree).coeffs
        self.problem = self.problem_at(degree)
        self.problem.restore(old.state())
        self._start_state, self._start_t = state, self.t
        if stepper is not None:
            self._start_dt, self._start_memory = stepper.dt, stepper.memory()
            self.steps_before += stepper.steps
            self.rhs_before += stepper.n_rhs
            self.rejected_before += stepper.rejected
        self._build()

    # ------------------------------------------------------------------ stepping
    def step(self) -> StepInfo:
        """Advance one accepted step; sets :attr:`stop_reason` when a stop rule fires."""
        if self.stepper is None:
            self._build()
        self.info = self.stepper.step(self.stepping.t_end)
        for h in self.handlers:
            h.on_step(self)
        for rule in self.stop_rules:
            reason = None if rule.failure else rule.check(self)
            if reason:
                self.stop_reason = reason
                for h in self.handlers:
                    h.on_stop(self)
                break
        return self.info

    def finished(self) -> bool:
        t_end = self.stepping.t_end
        return self.stop_reason is not None or self.t >= t_end - 1e-12 * max(1.0, abs(t_end))

    def run(self) -> RunResult:
        """Step until a stop rule fires or ``t_end``; returns the :class:`RunResult`.

        Numerical trouble does not raise: the result has ``status = "failed"``,
        the message, and every handler holds the last good state.  Nor does an
        interrupt (Ctrl-C, or SIGTERM under ``capsort run``): ``status =
        "interrupted"``, so the series and the summary up to the last accepted step
        are written; the checkpoint on disk is the last one written (``capsort resume``
        continues from it).
        """
        self._wall0 = time.perf_counter()
        if self.stepper is None:
            self._build()
        for h in self.handlers:
            h.on_start(self)
        try:
            while not self.finished():
                self.step()
            if self.stop_reason is None:
                self.stop_reason = "t_end"
            self.status = "done"
        except NumericalTrouble as exc:
            self.status, self.message = "failed", self.problem.explain(exc)
            self.stop_reason = "failure"
            log.error("run failed: %s (the last checkpoint is kept)", self.message)
        except KeyboardInterrupt:
            self.status, self.stop_reason = "interrupted", "interrupted"
            self.message = f"interrupted at t = {self.t:.4g}"
            log.warning("run %s (the last checkpoint is kept)", self.message)
        finally:
            for h in self.handlers:
                h.on_end(self)
        return self.result()

    # ------------------------------------------------------------------ results
    def summary(self) -> dict:
        """Scalars of ``summary.json``: the run's, the problem's and the handlers'."""
        s = dict(status=self.status, stop_reason=self.stop_reason, message=self.message,
                 steps=self.steps, wall_time_s=self.wall_time, setup_s=self.setup_s,
                 t_end=float(self.t), time_scheme=self.stepping.scheme,
                 rhs_evaluations=self.rhs_before + (self.stepper.n_rhs if self.stepper else 0),
                 rejected_steps=self.rejected_before
                 + (self.stepper.rejected if self.stepper else 0))
        s.update(self.problem.summary())
        for item in self.handlers + self.stop_rules:
            s.update(item.summary())
        s.update(self.extra_summary)
        # finished but not resolved (a failed run's message says why it failed)
        s["suspect"] = None if self.status == "failed" else suspect(s)
        return s

    def result(self) -> RunResult:
        series = self.handler(Series)
        snaps = self.handler(Snapshots)
        return RunResult(series.arrays() if series else {}, self.summary(), None,
                         snaps.snapshots if snaps else [])
