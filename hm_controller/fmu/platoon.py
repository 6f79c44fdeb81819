"""A platoon as FMU instances and connections: what the FMU engine runs and the SSP export writes.

The platoon of ``docs/simulation_loop.md`` as FMUs: a ``Leader``, per CAV a ``HumanDriver``, an
``HMController`` and a ``Vehicle``, and per upstream human-driven vehicle a ``HumanDriver`` (IDM)
and a ``Vehicle`` (:func:`platoon_instances`), with the direct connections a generic master uses
(:func:`platoon_connections`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.leader import SpeedProfile
from ..sim.spec import PlatoonSpec
from ..validation import ParameterError
from .parameters import controller_params, driver_params, leader_params, vehicle_params

__all__ = ["Instance", "platoon_instances", "platoon_connections"]


@dataclass(frozen=True)
class Instance:
    """One FMU instance of the platoon: name, model and its start values (parameters, inputs)."""

    name: str
    model: str
    params: dict


def platoon_instances(spec: PlatoonSpec, profile: SpeedProfile, gaps0, plans0) -> list:
    """The FMU instances of a platoon with their parameters and initial inputs.

    Names: ``leader``; per CAV ``i``: ``driver{i}`` (absent for the recorded driver, which the
    master plays), ``controller{i}``, ``vehicle{i}``; per upstream vehicle ``j``: ``driver{j}``
    (IDM) and ``vehicle{j}``. Vehicle ``i`` starts at ``x_i = -sum_{l<=i}(gap_l + L)`` [m] with
    the leader's initial speed; each controller's ``plan_out`` starts at its initial plan. An MPC
    driver with weights of its own (``DriverModel.weights``, docs/conventions.md, section 8.1)
    gets them as its ``human_*`` parameters, the controller keeps the belief.
    """
    cfg, L, n, m = spec.config, spec.vehicle_length, spec.n_cav, spec.n_upstream
    dt = cfg.dt
    v0 = float(profile.speed(np.array([0.0]))[0])
    x0 = np.concatenate([[0.0], -np.cumsum(np.asarray(gaps0, dtype=float) + L)])
    state = lambda i: {"speed": v0, "pred_speed": v0, "position": float(x0[i]),  # noqa: E731
                       "pred_position": float(x0[i - 1])}
    out = [Instance("leader", "Leader", leader_params(profile, dt))]
    for i in range(1, n + 1):
        if spec.driver.kind in ("mpc", "idm"):
            p = driver_params(spec.driver.kind, spec.driver.reaction_delay, cfg, L, spec.driver.idm or spec.idm,
                              spec.driver.weights_of(i - 1))
            out.append(Instance(f"driver{i}", "HumanDriver", {**p, **state(i)}))
        p = controller_params(cfg, spec.schedule(), L, plans0[i - 1])
        p.update(state(i), plan_valid=i >= 2, plan_age=1)
        out.append(Instance(f"controller{i}", "HMController", p))
        out.append(Instance(f"vehicle{i}", "Vehicle", vehicle_params(spec.vehicle, float(x0[i]), v0)))
    for j in range(n + 1, n + m + 1):
        p = driver_params("idm", spec.upstream_reaction_delay, cfg, L, spec.idm)
        out.append(Instance(f"driver{j}", "HumanDriver", {**p, **state(j)}))
        out.append(Instance(f"vehicle{j}", "Vehicle", vehicle_params(spec.vehicle, float(x0[j]), v0)))
    return out


def platoon_connections(spec: PlatoonSpec) -> list:
    """Direct connections ``(from instance, output, to instance, input)`` of the platoon.

    What a generic master (the ``jacobi`` coupling, the SSP export) uses: each vehicle's
    ``x, v`` feed its own and its follower's driver and controller; the driver's ``u`` and
    ``u_valid`` feed the controller; the controller's ``u`` feeds the vehicle and its
    ``machine_plan, alpha_plan`` the MPC driver; ``plan_out`` of CAV ``i - 1`` feeds ``plan_in``
    of CAV ``i`` (V2V delay of one step); an upstream driver's ``u`` feeds its vehicle.
    """
    if spec.driver.kind == "recorded":
        raise ParameterError("the recorded driver has no FMU: it needs the sequential coupling")
    n, m = spec.n_cav, spec.n_upstream
    veh = lambda i: "leader" if i == 0 else f"vehicle{i}"  # noqa: E731
    out = []
    for i in range(1, n + m + 1):
        targets = [f"driver{i}"] + ([f"controller{i}"] if i <= n else [])
        for tgt in targets:
            out += [(veh(i), "v", tgt, "speed"), (veh(i), "x", tgt, "position"),
                    (veh(i - 1), "v", tgt, "pred_speed"), (veh(i - 1), "x", tgt, "pred_position")]
        if i <= n:
            out += [(f"driver{i}", "u", f"controller{i}", "u_driver"),
                    (f"driver{i}", "u_valid", f"controller{i}", "driver_active"),
                    (f"controller{i}", "u", f"vehicle{i}", "u")]
            if spec.driver.kind == "mpc":
                out += [(f"controller{i}", "machine_plan", f"driver{i}", "machine_plan"),
                        (f"controller{i}", "alpha_plan", f"driver{i}", "alpha_plan")]
            if i >= 2:
                out.append((f"controller{i - 1}", "plan_out", f"controller{i}", "plan_in"))
        else:
            out.append((f"driver{i}", "u", f"vehicle{i}", "u"))
    return out
