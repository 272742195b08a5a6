"""A scenario's reference over time: evaluated at one time, or for a whole run at once.

The reference of a scenario without a gait (:class:`vffasa.sim.scenarios.Scenario`) is a function
of time alone: height steps, base shifts (a C¹ ramp) and sines summed about the standing pose,
their Euler-angle rates turned into the world angular velocity (eq. 16;
:meth:`vffasa.controllers.Reference.from_euler_rates`). :class:`ScenarioReference` evaluates it

* at one time, ``reference(t)`` — what :meth:`vffasa.sim.scenarios.Scenario.reference` and a
  user's own loop call, and
* at every plant step of a run, :meth:`ScenarioReference.timeline` — what
  :func:`vffasa.sim.simulate` reads by index. The sines and the RPY-Jacobian conversion are then
  taken for all the steps at once (one array operation per term instead of a dozen small ones a
  step), with the same IEEE operations in the same order, so every value equals ``reference(k
  dt)`` bit for bit (``tests/test_reference_timeline.py``).

:func:`reference_timeline` gives any reference function (a gait's, a user's) the same indexed
form, evaluating it at each step when it has no timeline of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TypeVar, cast, overload

import numpy as np

from vffasa.controllers.base import Reference

__all__ = ["AtTimes", "ScenarioReference", "reference_timeline", "smoothstep"]

#: A height step: (time [s], height [m]).
HeightAt = tuple[float, float]
#: A base shift: (start [s], ramp [s], offset in {w} (3,) [m]).
Shift = tuple[float, float, np.ndarray]
#: A sine: (start [s], end [s], ω = 2πf [rad/s], A, A ω, −A ω ω), amplitudes (n,) paper order.
Sine = tuple[float, float, float, np.ndarray, np.ndarray, np.ndarray]


def smoothstep(s: float) -> tuple[float, float, float]:
    """C¹ ramp 3s² − 2s³ on [0, 1] and its first two derivatives with respect to s."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return 3 * s * s - 2 * s**3, 6 * s - 6 * s * s, 6 - 12 * s


class ScenarioReference:
    """``t ↦`` the reference of a scenario without a gait (paper order).

    The per-run constants (standing pose, height steps, shift offsets, sine amplitudes) are
    given once. Where the reference is constant — no sine in its window, each shift not started
    or done, the same height steps passed (most of a run: standing, pushes) — it is computed
    once per such segment and the same :class:`Reference` returned, its arrays read-only;
    elsewhere every call returns fresh arrays.

    Args:
        q0: The pose before any step, shift or sine (6 + n_torso,) [rad, m].
        heights: The height steps, in the scenario's order.
        shifts: The base shifts, in order.
        sines: The sines, in order (amplitudes and their products with ω as
            :meth:`vffasa.sim.scenarios.Scenario.reference` evaluates them, left to right).
    """

    def __init__(
        self,
        q0: np.ndarray,
        heights: Sequence[HeightAt],
        shifts: Sequence[Shift],
        sines: Sequence[Sine],
    ) -> None:
        self.q0 = q0
        self.heights = tuple(heights)
        self.shifts = tuple(shifts)
        self.sines = tuple(sines)
        self._segments: dict[tuple[bool, ...], Reference] = {}

    # -------------------------------------------------------------- one time
    def _steps_and_shifts(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, v, a of the height steps and shifts at t (fresh arrays), before any sine."""
        n = self.q0.shape[0]
        q = self.q0.copy()
        v = np.zeros(n)
        a = np.zeros(n)
        for time, height in self.heights:
            if t >= time:
                q[5] = height
        for start, ramp, off in self.shifts:
            s, ds, dds = smoothstep((t - start) / ramp if ramp > 0 else 1.0)
            q[3:6] += s * off
            if ramp > 0:
                v[3:6] += ds / ramp * off
                a[3:6] += dds / ramp**2 * off
        return q, v, a

    def _key(self, t: float) -> tuple[bool, ...] | None:
        """The constant segment ``t`` is in (None: a shift is under way at ``t``).

        Which height steps have passed and where each shift's ramp is (not started or done:
        :func:`smoothstep`'s 0 and 1, zero rates).
        """
        key: list[bool] = [t >= time for time, _ in self.heights]
        for start, ramp, _ in self.shifts:
            if ramp > 0:
                u = (t - start) / ramp
                if 0.0 < u < 1.0:
                    return None
                key.append(u >= 1.0)
        return tuple(key)

    def _segment(self, key: tuple[bool, ...], t: float) -> Reference:
        """The constant reference of segment ``key`` (``t`` in it), computed once."""
        ref = self._segments.get(key)
        if ref is None:
            ref = Reference.from_euler_rates(*self._steps_and_shifts(t))
            for x in (ref.q_d, ref.v_d, ref.a_d):
                x.flags.writeable = False
            self._segments[key] = ref
        return ref

    def _moving(self, t: float) -> Reference:
        """The reference at ``t`` while a shift is under way: every term afresh."""
        q, v, a = self._steps_and_shifts(t)
        for start, end, w, amp, amp_w, amp_ww in self.sines:
            if start <= t <= end:
                ph = w * (t - start)
                sin_ph = math.sin(ph)
                q += amp * sin_ph
                v += amp_w * math.cos(ph)
                a += amp_ww * sin_ph
        return Reference.from_euler_rates(q, v, a)

    def __call__(self, t: float) -> Reference:
        """The reference at ``t`` [s]."""
        key = self._key(t)
        if key is None:
            return self._moving(t)
        ref = self._segment(key, t)
        # Sines on a constant segment: its q plus each sine; its rates are zero, so v and a
        # are the sines' alone (0 + x is x).
        q_s: np.ndarray | None = None
        for start, end, w, amp, amp_w, amp_ww in self.sines:
            if start <= t <= end:
                ph = w * (t - start)
                sin_ph = math.sin(ph)
                if q_s is None:
                    q_s, v_s, a_s = (
                        ref.q_d + amp * sin_ph,
                        amp_w * math.cos(ph),
                        amp_ww * sin_ph,
                    )
                else:
                    q_s += amp * sin_ph
                    v_s += amp_w * math.cos(ph)
                    a_s += amp_ww * sin_ph
        if q_s is None:
            return ref
        return Reference.from_euler_rates(q_s, v_s, a_s)

    # -------------------------------------------------------------- every step of a run
    def timeline(self, dt: float, start: int, stop: int) -> list[Reference]:
        """The reference at every plant step ``k`` in [start, stop), at ``t = k dt``.

        Entry ``k - start`` is step ``k``'s and equals ``self(k * dt)`` bit for bit: the
        constant segments are the same shared objects; the steps under a sine on a constant
        segment take their sines and their RPY-Jacobian conversion for all steps at once
        (their arrays are read-only rows of one table per run); the steps of a shift under way
        (a quarter of a second in the fault scenarios) are evaluated one by one.

        Args:
            dt: Plant step [s].
            start: First step.
            stop: One past the last step.
        """
        out: list[Reference | None] = [None] * (stop - start)
        t = np.arange(start, stop) * dt  # k dt: float(k) * dt, as the scalar times
        # Each step's segment as bits: the height steps passed, each ramped shift done.
        code = np.zeros(t.shape[0], dtype=np.int64)
        moving = np.zeros(t.shape[0], dtype=bool)
        bit = 0
        for time, _ in self.heights:
            code |= (t >= time).astype(np.int64) << bit
            bit += 1
        for s, ramp, _ in self.shifts:
            if ramp > 0:
                u = (t - s) / ramp
                moving |= (u > 0.0) & (u < 1.0)
                code |= (u >= 1.0).astype(np.int64) << bit
                bit += 1
        sine = np.zeros(t.shape[0], dtype=bool)
        for s, e, *_ in self.sines:
            sine |= (s <= t) & (t <= e)
        # One shared reference per segment; a shift under way, afresh.
        segments: dict[int, Reference] = {}
        codes = code.tolist()
        for i in np.nonzero(~moving)[0].tolist():
            c = codes[i]
            if c not in segments:  # the segment's first step
                ti = float(t[i])
                key = self._key(ti)
                assert key is not None  # not moving
                segments[c] = self._segment(key, ti)
        for k, (c, ti, on, mv) in enumerate(
            zip(codes, t.tolist(), sine.tolist(), moving.tolist(), strict=True)
        ):
            if mv:
                out[k] = self._moving(ti)
            elif not on:
                out[k] = segments[c]
        rows = np.nonzero(sine & ~moving)[0]
        if rows.size:
            base = np.array([segments[c].q_d for c in code[rows].tolist()])
            q, v, a = self._sines(t[rows], base)
            for k, q_k, v_k, a_k in zip(rows.tolist(), q, v, a, strict=True):  # row views
                out[k] = Reference(q_k, v_k, a_k)
        return cast(list[Reference], out)  # every step is moving, constant or under a sine

    def _sines(self, t: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, v, a (m, n) of :meth:`__call__`'s sine branch at the times ``t`` (m,), read-only.

        The same operations as the scalar branch, element for element: ``math.sin`` and
        ``math.cos`` (libm, as there) of the same phases, then one broadcast product or sum per
        term; the first sine at a time sets v and a, later ones add (as there: 0 + x would turn
        a −0.0 into +0.0).
        """
        m, n = base.shape
        q, v, a = base.copy(), np.zeros((m, n)), np.zeros((m, n))
        started = np.zeros(m, dtype=bool)
        for start, end, w, amp, amp_w, amp_ww in self.sines:
            on = (start <= t) & (t <= end)
            if not on.any():
                continue
            ph = (w * (t[on] - start)).tolist()
            sin_ph = np.array([math.sin(x) for x in ph])[:, None]
            cos_ph = np.array([math.cos(x) for x in ph])[:, None]
            first = ~started[on]
            rows = np.nonzero(on)[0]
            new, old = rows[first], rows[~first]
            q[new] = base[new] + amp * sin_ph[first]
            v[new] = amp_w * cos_ph[first]
            a[new] = amp_ww * sin_ph[first]
            q[old] += amp * sin_ph[~first]
            v[old] += amp_w * cos_ph[~first]
            a[old] += amp_ww * sin_ph[~first]
            started |= on
        _world_rates(q, v, a)
        for x in (q, v, a):
            x.flags.writeable = False
        return q, v, a


def _world_rates(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """:meth:`Reference.from_euler_rates`'s conversion of rows (m, n), in place in ``v``, ``a``.

    Rows whose Euler rates and accelerations are all zero are left as they are (as there). The
    RPY Jacobian and its time derivative are Pinocchio's (``pin.rpy.computeRpyJacobian`` and
    ``computeRpyJacobianTimeDerivative``, world frame) entry for entry — the same products of
    libm's sines and cosines — and the products with the rates are NumPy's stacked matmul, which
    takes the same BLAS kernel as the 3 × 3 products there.
    """
    moving = np.nonzero(np.any(v[:, 0:3] != 0.0, axis=1) | np.any(a[:, 0:3] != 0.0, axis=1))[0]
    if moving.size == 0:
        return
    pitch, yaw = q[moving, 1].tolist(), q[moving, 2].tolist()
    sp = np.array([math.sin(x) for x in pitch])
    cp = np.array([math.cos(x) for x in pitch])
    sy = np.array([math.sin(x) for x in yaw])
    cy = np.array([math.cos(x) for x in yaw])
    rpy_dot = v[moving, 0:3][:, :, None]  # a copy: v is overwritten below
    dp, dy = rpy_dot[:, 1, 0], rpy_dot[:, 2, 0]
    m = moving.size
    J = np.zeros((m, 3, 3))
    J[:, 0, 0], J[:, 0, 1] = cp * cy, -sy
    J[:, 1, 0], J[:, 1, 1] = cp * sy, cy
    J[:, 2, 0], J[:, 2, 2] = -sp, 1.0
    J_dot = np.zeros((m, 3, 3))
    J_dot[:, 0, 0], J_dot[:, 0, 1] = -sp * cy * dp - cp * sy * dy, -cy * dy
    J_dot[:, 1, 0], J_dot[:, 1, 1] = cp * cy * dy - sp * sy * dp, -sy * dy
    J_dot[:, 2, 0] = -cp * dp
    rpy_ddot = a[moving, 0:3][:, :, None]
    v[moving, 0:3] = np.matmul(J, rpy_dot)[:, :, 0]
    a[moving, 0:3] = np.matmul(J, rpy_ddot)[:, :, 0] + np.matmul(J_dot, rpy_dot)[:, :, 0]


_T = TypeVar("_T")


class AtTimes(Sequence[_T]):
    """``function`` read by step index: entry ``k`` is ``function(times[k])``, evaluated when read.

    The read-by-index form of a function of time that has no timeline of its own (a gait's
    reference, a user's): the loops read every such input by step index.

    Args:
        function: The function of time [s].
        times: The steps' times [s].
    """

    def __init__(self, function: Callable[[float], _T], times: Sequence[float]) -> None:
        self._function, self._times = function, times

    @overload
    def __getitem__(self, k: int) -> _T: ...
    @overload
    def __getitem__(self, k: slice) -> Sequence[_T]: ...
    def __getitem__(self, k: int | slice) -> _T | Sequence[_T]:
        if isinstance(k, slice):
            return [self._function(t) for t in self._times[k]]
        return self._function(self._times[k])

    def __len__(self) -> int:
        return len(self._times)


def reference_timeline(
    reference: Callable[[float], Reference], dt: float, start: int, stop: int
) -> Sequence[Reference]:
    """``reference`` at the plant steps [start, stop) of a run: entry ``k - start`` at ``k dt``.

    A :class:`ScenarioReference` gives its :meth:`~ScenarioReference.timeline`; any other
    function (a gait's, a user's) is evaluated at ``k dt`` when step ``k`` is read.
    """
    if isinstance(reference, ScenarioReference):
        return reference.timeline(dt, start, stop)
    return AtTimes(reference, [k * dt for k in range(start, max(start, stop))])
