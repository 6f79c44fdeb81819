"""SUMO's own takeover model as the baseline: its ``CACC`` car-following model with the ToC device.

``hmcacc baseline sumo-toc`` (docs/sumo.md). The CAVs are SUMO vehicles of the car-following
model ``CACC`` (time headway ``cacc_headway``, standstill gap ``standstill_gap``: the CACC gap
``g_m^ref`` of the preset) equipped with SUMO's transition-of-control (ToC) device; at the
takeover time every CAV receives a take-over request and, after the device's response time, is
driven by the *manual* vehicle type (SUMO's IDM with the human's headway ``human_headway``). The
leader follows the scenario's speed profile, the upstream vehicles are SUMO IDM vehicles with the
preset's :class:`~hm_controller.sim.drivers.IDMParams`, as on the ``sumo`` engine.

Two scenarios, the same for both sides of the table: Case 1 (cruise, takeover at
``case1.t_takeover``) and Case 3's hard brake with the takeover requested when the leader brakes
(``case3.t_brake``). hmcacc's side runs its direct, constant (30 %) and linear-gradient strategies
on the ``sumo`` engine with the same leader and upstream traffic. Both sides are measured with
:func:`hm_controller.sim.measures.summarize`.
"""

from __future__ import annotations

import logging
import math
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..sim.leader import ConstantSpeed, HardBrake
from ..sim.loop import Collision, SimResult
from ..sim.measures import summarize
from .presets import Preset
from .scenarios import CASE1_STRATEGIES, Scenario, case1, case3, run_scenario
from ..validation import ParameterError, check_nonnegative, check_positive, check_range
from ..sim.engines.sumo import ROAD_MARGIN, sumo_command, vtype_xml
from ..sim.engines.sumo_network import cached_straight_road, require_sumo, sumo_binary

__all__ = ["TocParams", "BASELINE_CASES", "WARM_UP", "run_toc", "strategy_scenario", "baseline", "baseline_markdown",
           "baseline_csv", "sumo_available", "reproduce_section"]

log = logging.getLogger(__name__)

#: The scenarios of the baseline.
BASELINE_CASES = ("case1", "case3")


@dataclass(frozen=True)
class TocParams:
    """Parameters of SUMO's ToC device (``device.toc.*``, SUMO's ToC_Device documentation).

    Parameters
    ----------
    response_time : float
        ``responseTime``: time from the take-over request to the driver taking control [s], >= 0
        (default 0.8 s, the preset's reaction delay; SUMO's own default samples it at random).
    lead_time : float
        ``timeTillMRM`` of the request: time until a minimum risk manoeuvre starts if the driver
        has not taken over [s], > 0.
    initial_awareness : float
        ``initialAwareness`` right after the takeover [-] in (0, 1] (1: no perception errors,
        a deterministic run).
    recovery_rate : float
        ``recoveryRate``: awareness recovered per second [1/s], > 0.
    mrm_decel : float
        ``mrmDecel``: deceleration of the minimum risk manoeuvre [m/s^2], > 0.
    open_gap_headway : float or None
        ``ogNewTimeHeadway``: time headway the automation opens before the takeover [s]
        (``None``: no gap opening).
    open_gap_max_decel : float
        ``ogMaxDecel``: largest deceleration while opening the gap [m/s^2], > 0.
    """

    response_time: float = 0.8
    lead_time: float = 10.0
    initial_awareness: float = 1.0
    recovery_rate: float = 0.1
    mrm_decel: float = 1.5
    open_gap_headway: float | None = None
    open_gap_max_decel: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "response_time", check_nonnegative("toc.response_time", self.response_time))
        object.__setattr__(self, "lead_time", check_positive("toc.lead_time", self.lead_time))
        object.__setattr__(self, "initial_awareness",
                           check_range("toc.initial_awareness", self.initial_awareness, 0.0, 1.0, lo_open=True))
        object.__setattr__(self, "recovery_rate", check_positive("toc.recovery_rate", self.recovery_rate))
        object.__setattr__(self, "mrm_decel", check_positive("toc.mrm_decel", self.mrm_decel))
        if self.open_gap_headway is not None:
            object.__setattr__(self, "open_gap_headway", check_positive("toc.open_gap_headway",
                                                                        self.open_gap_headway))
        object.__setattr__(self, "open_gap_max_decel", check_positive("toc.open_gap_max_decel",
                                                                      self.open_gap_max_decel))

    def device_params(self) -> dict:
        """The ``device.toc.*`` parameters of the automated vehicle type."""
        p = {"has.toc.device": "true", "device.toc.manualType": "manual", "device.toc.automatedType": "cacc",
             "device.toc.responseTime": repr(self.response_time),
             "device.toc.initialAwareness": repr(self.initial_awareness),
             "device.toc.recoveryRate": repr(self.recovery_rate), "device.toc.mrmDecel": repr(self.mrm_decel),
             "device.toc.dynamicToCThreshold": "0", "device.toc.lcAbstinence": "0"}
        if self.open_gap_headway is not None:
            p.update({"device.toc.ogNewTimeHeadway": repr(self.open_gap_headway),
                      "device.toc.ogMaxDecel": repr(self.open_gap_max_decel), "device.toc.ogChangeRate": "1.0",
                      "device.toc.ogNewSpaceHeadway": "0"})
        return p


def _scenario(preset: Preset, case: str) -> tuple:
    """``(leader profile, duration [s], takeover time [s])`` of a baseline case."""
    if case == "case1":
        return ConstantSpeed(preset.cruise_speed), preset.case1.duration, preset.case1.t_takeover
    if case == "case3":
        c = preset.case3
        return (HardBrake(preset.cruise_speed, c.t_brake, c.decel, min(c.v_end, preset.cruise_speed)),
                c.duration, c.t_brake)
    raise ParameterError(f"baseline case must be one of {', '.join(BASELINE_CASES)}, got {case!r}")


def strategy_scenario(preset: Preset, case: str, strategy: str) -> Scenario:
    """hmcacc's takeover ``strategy`` on a baseline case (on Case 3 requested at the brake)."""
    if case == "case1":
        return case1(preset, strategy)
    base = case3(preset, 0.0)
    sch = case1(preset, strategy, t_takeover=preset.case3.t_brake).schedule
    return Scenario(f"case3 {strategy}", "case3", base.leader, base.duration, sch)


#: Cruise before the recorded run [s]: inserted at the CACC gap, SUMO's CACC first brakes (up to
#: 1.6 m/s^2) and its ACC behind the human leader settles at about 9 m; after 60 s every speed is
#: within 5 mm/s of the cruise speed, so the upstream oscillation measures the takeover only.
WARM_UP = 60.0


def run_toc(preset: Preset, case: str, toc: TocParams | None = None, n_upstream: int | None = None,
            warm_up: float = WARM_UP) -> SimResult:
    """SUMO's CACC + ToC platoon on ``case`` (``case1`` or ``case3``), as a :class:`SimResult`.

    The CAVs are inserted at the CACC gap ``standstill_gap + cacc_headway v`` [m], the upstream
    vehicles at the IDM equilibrium gap, all at the cruise speed, and cruise for ``warm_up`` [s]
    behind the leader; the state then is step 0 of the result (its gaps are
    ``initial_gaps``). The accelerations recorded are SUMO's ``(v(k+1) - v(k)) / dt``; a gap
    <= 0 ends the run with a collision record.
    """
    warm_up = check_nonnegative("warm_up", warm_up)
    api = require_sumo()
    toc = TocParams() if toc is None else toc
    profile, duration, t_req = _scenario(preset, case)
    dt, L = preset.dt, preset.vehicle_length
    n, m = preset.n_cav, preset.n_upstream if n_upstream is None else n_upstream
    N = int(round(duration / dt))
    v0 = profile.sample(dt, N)
    vc = float(v0[0])
    idm = preset.idm
    gaps0 = np.array([preset.standstill_gap + preset.cacc_headway * vc] * n + [idm.equilibrium_gap(vc)] * m)
    x0 = np.concatenate([[0.0], -np.cumsum(gaps0 + L)])
    lead_pos = float(-x0[-1] + L + ROAD_MARGIN)
    n_warm = int(round(warm_up / dt))
    net = cached_straight_road(lead_pos + (float(np.sum(v0)) + n_warm * vc) * dt + 2 * ROAD_MARGIN,
                               10.0 * math.ceil((1.5 * max(idm.v0, float(np.max(v0))) + 10.0) / 10.0))
    ids = ["leader"] + [f"cav{i}" for i in range(1, n + 1)] + [f"up{j}" for j in range(1, m + 1)]
    params = "".join(f'    <param key="{k}" value="{v}"/>\n' for k, v in toc.device_params().items())
    emergency = max(-preset.a_min_veh, idm.b) if math.isfinite(preset.a_min_veh) else 1e4
    cacc = vtype_xml("cacc", "CACC", L, accel=preset.a_max_veh, decel=idm.b, emergency=emergency,
                     min_gap=preset.standstill_gap, max_speed=idm.v0, tau=preset.cacc_headway,
                     extra=f' tauCACCToACC="{preset.cacc_headway!r}"')
    xml = ["<routes>\n",
           # the leader's decel is what SUMO's CACC assumes it can brake at (its safe speed)
           vtype_xml("leader", "Krauss", L, accel=preset.a_max_veh, decel=idm.b, emergency=1e4, min_gap=0.0,
                     max_speed=1e3),
           cacc.replace("/>\n", ">\n") + params + "  </vType>\n",
           vtype_xml("manual", "IDM", L, accel=idm.a, decel=idm.b, emergency=emergency, min_gap=preset.standstill_gap,
                     max_speed=idm.v0, tau=preset.human_headway, extra=f' delta="{idm.delta!r}" stepping="{dt!r}"'),
           vtype_xml("upstream", "IDM", L, accel=idm.a, decel=idm.b, emergency=emergency, min_gap=idm.s0,
                     max_speed=idm.v0, tau=idm.T, extra=f' delta="{idm.delta!r}" stepping="{dt!r}"'),
           '  <route id="platoon" edges="road"/>\n']
    for j, vid in enumerate(ids):
        tid = "leader" if j == 0 else ("cacc" if j <= n else "upstream")
        xml.append(f'  <vehicle id="{vid}" type="{tid}" route="platoon" depart="0" departPos="{float(lead_pos + x0[j])!r}" '
                   f'departSpeed="{vc!r}" departLane="0" insertionChecks="none"/>\n')
    xml.append("</routes>\n")
    tmp = Path(tempfile.mkdtemp(prefix="hmcacc-toc-"))
    x, v, a = np.zeros((N + 1, n + m + 1)), np.zeros((N + 1, n + m + 1)), np.zeros((N + 1, n + m + 1))
    collision, k_end = None, N
    k_req = int(round(t_req / dt))
    try:
        (tmp / "toc.rou.xml").write_text("".join(xml))
        api.start(sumo_command(sumo_binary("sumo"), net, tmp / "toc.rou.xml", dt, False))
        api.simulationStep()
        api.vehicle.setSpeedMode("leader", 0)
        for vid in ids:
            api.vehicle.setLaneChangeMode(vid, 0)
        for _ in range(n_warm):
            api.vehicle.setSpeed("leader", vc)
            api.simulationStep()
        odo0 = np.array([api.vehicle.getDistance(vid) for vid in ids])
        x[0] = x0 = odo0 - odo0[0] + x0 - x0[0]
        v[0] = [api.vehicle.getSpeed(vid) for vid in ids]
        gaps0 = x0[:-1] - x0[1:] - L
        for k in range(N):
            if k == k_req:
                for vid in ids[1:n + 1]:
                    api.vehicle.setParameter(vid, "device.toc.requestToC", repr(toc.lead_time))
            api.vehicle.setSpeed("leader", float(v0[k + 1]))
            api.simulationStep()
            x[k + 1] = x0 + np.array([api.vehicle.getDistance(vid) for vid in ids]) - odo0
            v[k + 1] = [api.vehicle.getSpeed(vid) for vid in ids]
            a[k + 1] = [api.vehicle.getAcceleration(vid) for vid in ids]
            gap = np.concatenate([[np.nan], x[k + 1, :-1] - x[k + 1, 1:] - L])
            collision = Collision.detect(k + 1, dt, gap, v[k + 1])
            if collision is not None:
                k_end = k + 1
                break
        states = [api.vehicle.getParameter(vid, "device.toc.state") for vid in ids[1:n + 1]]
    finally:
        try:
            api.close()
        except Exception as exc:  # a SUMO that did not start
            log.debug("closing SUMO: %s", exc)
        shutil.rmtree(tmp, ignore_errors=True)
    a[0, 0] = (v0[1] - v0[0]) / dt
    a[1:, 0] = np.diff(v[:, 0]) / dt
    s = slice(0, k_end + 1)
    gap = np.full((k_end + 1, n + m + 1), np.nan)
    gap[:, 1:] = x[s, :-1] - x[s, 1:] - L
    nan = np.full((k_end, n + m + 1), np.nan)
    n_p = preset.controller.horizon - 1
    return SimResult(t=np.arange(k_end + 1) * dt, x=x[s], v=v[s], a=a[s], gap=gap, u=np.diff(v[s], axis=0) / dt,
                     u_driver=nan, u_machine=nan.copy(), u_h_pred=nan.copy(), alpha_h=nan.copy(),
                     status=np.zeros((k_end, n), np.int8), plans=np.zeros((k_end, n, n_p)),
                     previews=np.zeros((k_end, n, n_p)), n_cav=n, n_upstream=m, initial_gaps=gaps0,
                     collision=collision, n_steps_planned=N,
                     meta={"engine": "sumo-toc", "case": case, "toc": toc.device_params(),
                           "takeover_request": t_req, "toc_states_at_end": states})


def _measures(preset: Preset, res: SimResult) -> dict:
    meas = summarize(res, gap_safe=preset.gap_safe, hard_brake=preset.hard_brake,
                     ttc_threshold=preset.ttc_threshold, v_ref=float(res.v[0, 0]),
                     speed_threshold=preset.case2.speed_threshold)
    n = res.n_cav
    ttc = [x for x in meas["min_ttc"][1:n + 1] if x is not None]
    return {"min_accel": meas["min_accel"][1:n + 1], "hard_braking_events": meas["hard_braking_events"][1:n + 1],
            "hard_braking_total": meas["hard_braking_total_cav"], "min_gap": meas["min_gap_cav"],
            "min_ttc": min(ttc) if ttc else None, "oscillation_duration": meas["oscillation_duration"],
            "collision": meas["collision"]}


def baseline(preset: Preset, toc: TocParams | None = None, cases=BASELINE_CASES) -> dict:
    """SUMO's CACC + ToC and hmcacc's strategies on each case, measured alike.

    Returns
    -------
    dict
        ``{"cases": {case: {row: measures}}, "toc": parameters, "runtime_s": ...}`` with rows
        ``sumo-toc`` and hmcacc's ``direct``, ``constant``, ``linear``; measures: per-CAV minimum
        acceleration [m/s^2] and hard-braking events, their total, the CAVs' minimum gap [m] and
        minimum TTC [s], the upstream oscillation duration [s], the collision (or ``None``).
    """
    toc = TocParams() if toc is None else toc
    t0 = time.perf_counter()
    out = {}
    for case in cases:
        _scenario(preset, case)
        rows = {"sumo-toc": _measures(preset, run_toc(preset, case, toc))}
        for s in CASE1_STRATEGIES[::-1]:
            res = run_scenario(preset, strategy_scenario(preset, case, s), engine="sumo",
                               position_update="semi-implicit")
            rows[f"hmcacc {s}"] = _measures(preset, res)
        out[case] = rows
    return {"cases": out, "toc": toc.device_params() | {"timeTillMRM": toc.lead_time},
            "preset": preset.name, "runtime_s": time.perf_counter() - t0}


def _fmt(x, nd=2) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


CASE_TITLES = {"case1": "Case 1 (cruise, takeover request at t = {t:g} s)",
               "case3": "Case 3 (hard brake, takeover request at the brake, t = {t:g} s)"}


def baseline_markdown(result: dict, preset: Preset) -> str:
    """The side-by-side table(s) in Markdown."""
    lines = ["## SUMO's CACC + ToC against hmcacc's takeover strategies", "",
             "SUMO's `CACC` model with the ToC device (manual model: SUMO's IDM, headway "
             f"{preset.human_headway:g} s) against hmcacc's strategies on the `sumo` engine; same leader, "
             "same upstream IDM traffic, same measures. ToC parameters: "
             + ", ".join(f"`{k.removeprefix('device.toc.')}` {v}" for k, v in result["toc"].items()
                         if k.startswith("device.toc.") and not k.endswith("Type") or k == "timeTillMRM") + ".", ""]
    for case, rows in result["cases"].items():
        t = preset.case1.t_takeover if case == "case1" else preset.case3.t_brake
        lines += [f"### {CASE_TITLES[case].format(t=t)}", "",
                  "| model | min accel CAV 1…n [m/s²] | hard brakes (< "
                  f"{preset.hard_brake:g} m/s²) | min gap [m] | min TTC [s] | upstream oscillation [s] | collision |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for name, r in rows.items():
            col = "—" if r["collision"] is None else f"t = {r['collision']['time']:.1f} s"
            lines.append(f"| {name} | {' / '.join(_fmt(x) for x in r['min_accel'])} | "
                         f"{' '.join(str(x) for x in r['hard_braking_events'])} (total {r['hard_braking_total']}) | "
                         f"{_fmt(r['min_gap'])} | {_fmt(r['min_ttc'])} | {_fmt(r['oscillation_duration'], 1)} | {col} |")
        lines.append("")
    return "\n".join(lines)


def baseline_csv(result: dict) -> str:
    """One row per case and model."""
    rows = ["case,model,cav,min_accel,hard_braking_events,min_gap_cav,min_ttc_cav,oscillation_duration,collision_time"]
    for case, models in result["cases"].items():
        for name, r in models.items():
            for i, (ma, hb) in enumerate(zip(r["min_accel"], r["hard_braking_events"]), start=1):
                rows.append(",".join([case, name, str(i), repr(round(ma, 10)), str(hb), repr(round(r["min_gap"], 10)),
                                      "" if r["min_ttc"] is None else repr(round(r["min_ttc"], 10)),
                                      "" if r["oscillation_duration"] is None else repr(r["oscillation_duration"]),
                                      "" if r["collision"] is None else repr(r["collision"]["time"])]))
    return "\n".join(rows) + "\n"


def sumo_available() -> bool:
    """Whether libsumo and sumolib can be imported (without importing them)."""
    from importlib.util import find_spec
    return find_spec("libsumo") is not None and find_spec("sumolib") is not None


def reproduce_section(preset: Preset) -> tuple:
    """For ``hmcacc reproduce``: ``({file name: text}, Markdown section, JSON summary)`` of the
    baseline with the default :class:`TocParams`, or ``({}, "", None)`` without SUMO."""
    import json
    if not sumo_available():
        log.info("SUMO is not installed: the sumo-toc baseline is left out of the report")
        return {}, "", None
    res = baseline(preset, TocParams(response_time=preset.reaction_delay))
    md = baseline_markdown(res, preset)
    return ({"sumo_toc.md": md + "\n", "sumo_toc.csv": baseline_csv(res),
             "sumo_toc.json": json.dumps(res, indent=2, allow_nan=False) + "\n"}, md, res)
