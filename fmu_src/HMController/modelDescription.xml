<?xml version="1.0" encoding="UTF-8"?>
<!-- HMController (FMI 3.0). The FMI 2.0 description is derived from this file by
     hm_controller.fmu.build (arrays become scalars name[i], value references vr + i - 1); the
     build adds version (the package version) and fixedInternalStepSize (the start value of dt). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="HMController"
  description="Human-machine shared controller of one CAV: Theorem 1 human reaction function, condensed game-based MPC (Theorem 2) with the constraints (36)-(37) solved by an active-set QP, authority schedules and the fusion of Eq. (6); one doStep is one control step on the inputs set at its start (hmcacc; docs/simulation_loop.md steps 1-5)"
  author="hmcacc"
  license="BSD-3-Clause"
  generationTool="hmcacc fmu build"
  instantiationToken="{e1a47c93-0b5d-4f28-8c6e-9d3b7a1f2c04}">

  <CoSimulation
    modelIdentifier="HMController"
    canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s2/m2"><BaseUnit m="-2" s="2"/></Unit>
    <Unit name="1/m2"><BaseUnit m="-2"/></Unit>
    <Unit name="s4/m2"><BaseUnit m="-2" s="4"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <EnumerationType name="Schedule" description="authority schedule (HMC_SCHED_* of hmc_core.h)">
      <Item name="constant" value="0" description="constant alpha_h"/>
      <Item name="direct" value="1" description="direct takeover"/>
      <Item name="linear" value="2" description="linear gradient"/>
      <Item name="gap_aware" value="3" description="gap-aware cap around an inner schedule"/>
    </EnumerationType>
    <EnumerationType name="QPStatus" description="QP status (HMC_STATUS_* of hmc_core.h)">
      <Item name="optimal" value="0" description="optimal, no bound violated"/>
      <Item name="softened" value="1" description="hard QP infeasible, slacks used"/>
      <Item name="fallback" value="2" description="fallback: full braking"/>
      <Item name="unenforceable" value="3" description="QP solved, but a bound the machine cannot influence is violated (e.g. alpha_h = 1 over the horizon)"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors: refused calls, invalid values, failed steps"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time [s]"/>
    <Float64 name="speed" valueReference="1" causality="input" variability="continuous" start="10.0" min="-1.0" max="200.0" unit="m/s" description="own speed v [m/s]"/>
    <Float64 name="pred_speed" valueReference="2" causality="input" variability="continuous" start="10.0" min="-1.0" max="200.0" unit="m/s" description="predecessor speed v_p [m/s]"/>
    <Float64 name="position" valueReference="3" causality="input" variability="continuous" start="-25.0" min="-1000000000.0" max="1000000000.0" unit="m" description="own position x [m]"/>
    <Float64 name="pred_position" valueReference="4" causality="input" variability="continuous" start="0.0" min="-1000000000.0" max="1000000000.0" unit="m" description="predecessor position x_p [m]; gap = x_p - x - vehicle_length"/>
    <Float64 name="u_driver" valueReference="5" causality="input" variability="continuous" start="0.0" min="-1000.0" max="1000.0" unit="m/s2" description="driver command [m/s2], used when driver_active"/>
    <Boolean name="driver_active" valueReference="6" causality="input" variability="discrete" start="false" description="true: fuse u_driver; false: fuse the predicted reaction u_h_pred"/>
    <Boolean name="plan_valid" valueReference="7" causality="input" variability="discrete" start="false" description="true: plan_in holds the predecessor's broadcast plan; false: no preview (zeros)"/>
    <Int32 name="plan_age" valueReference="8" causality="input" variability="discrete" start="1" min="0" max="1000000" description="age of plan_in in steps (aligned as shift_plan)"/>
    <Boolean name="takeover_request" valueReference="9" causality="input" variability="discrete" start="false" description="takeover request: the first rising edge sets t_takeover to the current time"/>
    <Float64 name="u" valueReference="20" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="fused command alpha_h u_driver + (1 - alpha_h) u_m, Eq. (6) [m/s2]"/>
    <Float64 name="u_m" valueReference="21" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="machine command u_m,1 [m/s2]"/>
    <Float64 name="u_h_pred" valueReference="22" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="predicted human reaction u_h,1 (Theorem 1) [m/s2]"/>
    <Float64 name="u_driver_used" valueReference="23" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="driver command used in the fusion [m/s2]"/>
    <Float64 name="alpha_h" valueReference="24" causality="output" variability="continuous" initial="calculated" description="human authority share alpha_h at this step [-]"/>
    <Float64 name="gap" valueReference="25" causality="output" variability="continuous" initial="calculated" unit="m" description="measured gap [m]"/>
    <Enumeration name="qp_status" valueReference="26" causality="output" variability="discrete" initial="calculated" declaredType="QPStatus" min="0" max="3" description="QP status (HMC_STATUS_* of hmc_core.h): 0 optimal (no bound violated), 1 softened (hard QP infeasible, slacks used), 2 fallback (full braking), 3 unenforceable (QP solved, but a bound the machine cannot influence is violated, e.g. alpha_h = 1 over the horizon)"/>
    <Int32 name="n_active" valueReference="27" causality="output" variability="discrete" initial="calculated" description="number of active constraints"/>
    <Float64 name="dt" valueReference="40" causality="parameter" variability="fixed" start="0.1" min="1e-06" max="10.0" unit="s" description="control interval dt [s]"/>
    <Int32 name="horizon" valueReference="41" causality="parameter" variability="fixed" start="30" min="2" max="64" description="horizon K (number of predicted states), at most 64; arrays use their first K-1 entries"/>
    <Float64 name="vehicle_length" valueReference="42" causality="parameter" variability="fixed" start="5.0" min="0.0" max="100.0" unit="m" description="vehicle length L [m]"/>
    <Float64 name="human_q_v" valueReference="43" causality="parameter" variability="fixed" start="1.0" min="0.0" max="1000000000000.0" unit="s2/m2" description="human model (Theorem 1): weight on dv [s2/m2]"/>
    <Float64 name="human_q_g" valueReference="44" causality="parameter" variability="fixed" start="0.1" min="0.0" max="1000000000000.0" unit="1/m2" description="human model (Theorem 1): weight on the gap error [1/m2]"/>
    <Float64 name="human_r" valueReference="45" causality="parameter" variability="fixed" start="1.0" min="1e-12" max="1000000000000.0" unit="s4/m2" description="human model (Theorem 1): weight on the own command [s4/m2]"/>
    <Float64 name="human_gap_ref" valueReference="46" causality="parameter" variability="fixed" start="14.0" min="0.0" max="1000000.0" unit="m" description="human model (Theorem 1): desired gap g_h^ref [m]"/>
    <Float64 name="human_q_v_terminal" valueReference="47" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="s2/m2" description="human model (Theorem 1): terminal weight on dv [s2/m2]; negative: equal to the running weight"/>
    <Float64 name="human_q_g_terminal" valueReference="48" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="1/m2" description="human model (Theorem 1): terminal weight on the gap error [1/m2]; negative: equal to the running weight"/>
    <Float64 name="machine_q_v" valueReference="49" causality="parameter" variability="fixed" start="0.5" min="0.0" max="1000000000000.0" unit="s2/m2" description="machine objective (Eq. (34)): weight on dv [s2/m2]"/>
    <Float64 name="machine_q_g" valueReference="50" causality="parameter" variability="fixed" start="0.01" min="0.0" max="1000000000000.0" unit="1/m2" description="machine objective (Eq. (34)): weight on the gap error [1/m2]"/>
    <Float64 name="machine_r" valueReference="51" causality="parameter" variability="fixed" start="8.0" min="1e-12" max="1000000000000.0" unit="s4/m2" description="machine objective (Eq. (34)): weight on the own command [s4/m2]"/>
    <Float64 name="machine_gap_ref" valueReference="52" causality="parameter" variability="fixed" start="7.0" min="0.0" max="1000000.0" unit="m" description="machine objective (Eq. (34)): desired gap g_m^ref [m]"/>
    <Float64 name="machine_q_v_terminal" valueReference="53" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="s2/m2" description="machine objective (Eq. (34)): terminal weight on dv [s2/m2]; negative: equal to the running weight"/>
    <Float64 name="machine_q_g_terminal" valueReference="54" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="1/m2" description="machine objective (Eq. (34)): terminal weight on the gap error [1/m2]; negative: equal to the running weight"/>
    <Float64 name="machine_headway" valueReference="73" causality="parameter" variability="fixed" start="0.0" min="0.0" max="100.0" unit="s" description="machine objective (Eq. (34)): time headway h [s] of the gap error g - g_m^ref - h v (docs/conventions.md, section 9); 0: constant spacing"/>
    <Int32 name="machine_headway_form" valueReference="74" causality="parameter" variability="fixed" start="0" min="0" max="1" description="time-headway form (HMC_HEADWAY_* of hmc_core.h): 0 predicted own speed over the horizon, 1 measured speed held (frozen)"/>
    <Float64 name="u_min" valueReference="55" causality="parameter" variability="fixed" start="-8.0" max="0.0" unit="m/s2" description="lower bound on u_m [m/s2] (-1e9 or below: none)"/>
    <Float64 name="u_max" valueReference="56" causality="parameter" variability="fixed" start="4.0" min="0.0" unit="m/s2" description="upper bound on u_m [m/s2] (1e9 or above: none)"/>
    <Float64 name="a_min" valueReference="57" causality="parameter" variability="fixed" start="-8.0" max="0.0" unit="m/s2" description="lower bound on the fused acceleration [m/s2] (-1e9 or below: none)"/>
    <Float64 name="a_max" valueReference="58" causality="parameter" variability="fixed" start="4.0" min="0.0" unit="m/s2" description="upper bound on the fused acceleration [m/s2] (1e9 or above: none)"/>
    <Float64 name="gap_min" valueReference="59" causality="parameter" variability="fixed" start="4.0" max="1000000.0" unit="m" description="minimum predicted gap [m] (-1e9 or below: none)"/>
    <Float64 name="v_min" valueReference="60" causality="parameter" variability="fixed" start="-1000000000.0" max="200.0" unit="m/s" description="lower bound on the predicted speed [m/s] (-1e9 or below: none)"/>
    <Float64 name="v_max" valueReference="61" causality="parameter" variability="fixed" start="1000000000.0" min="-1.0" unit="m/s" description="upper bound on the predicted speed [m/s] (1e9 or above: none)"/>
    <Float64 name="soft_penalty" valueReference="62" causality="parameter" variability="fixed" start="10000.0" min="1e-12" max="1000000000000.0" description="exact-penalty weight of the slacks when softened [-]"/>
    <Enumeration name="schedule" valueReference="63" causality="parameter" variability="fixed" declaredType="Schedule" start="0" description="authority schedule: 0 constant, 1 direct takeover, 2 linear gradient, 3 gap-aware"/>
    <Enumeration name="schedule_inner" valueReference="64" causality="parameter" variability="fixed" declaredType="Schedule" start="1" max="2" description="inner schedule of the gap-aware one: 0 constant, 1 direct, 2 linear"/>
    <Float64 name="alpha_h_const" valueReference="65" causality="parameter" variability="fixed" start="0.3" min="0.0" max="1.0" description="constant schedule: alpha_h [-]"/>
    <Float64 name="t_takeover" valueReference="66" causality="parameter" variability="fixed" start="2.0" min="-1000000000.0" max="1000000000.0" unit="s" description="takeover time [s] (direct, linear)"/>
    <Float64 name="ramp_time" valueReference="67" causality="parameter" variability="fixed" start="10.0" min="1e-15" max="1000000000.0" unit="s" description="linear gradient: ramp duration [s]"/>
    <Float64 name="ramp_start" valueReference="68" causality="parameter" variability="fixed" start="0.0" min="0.0" max="1.0" description="linear gradient: alpha_h before the ramp [-]"/>
    <Float64 name="ramp_end" valueReference="69" causality="parameter" variability="fixed" start="1.0" min="0.0" max="1.0" description="linear gradient: alpha_h after the ramp [-]"/>
    <Float64 name="cap" valueReference="70" causality="parameter" variability="fixed" start="0.3" min="0.0" max="1.0" description="gap-aware: cap on alpha_h before release [-]"/>
    <Float64 name="gap_threshold" valueReference="71" causality="parameter" variability="fixed" start="14.0" min="0.0" max="1000000.0" unit="m" description="gap-aware: gap that releases the cap [m]"/>
    <Float64 name="release_time" valueReference="72" causality="parameter" variability="fixed" start="5.0" min="0.0" max="1000000000.0" unit="s" description="gap-aware: time for the cap to rise to 1 [s]"/>
    <Float64 name="plan_in" valueReference="1000" causality="input" variability="continuous" start="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0" min="-1000.0" max="1000.0" unit="m/s2" description="predecessor's broadcast plan (predicted fused accelerations) [m/s2]">
      <Dimension start="63"/>
    </Float64>
    <Float64 name="plan_out" valueReference="1100" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="plan to broadcast: predicted fused accelerations u_1..u_K-1 [m/s2]">
      <Dimension start="63"/>
    </Float64>
    <Float64 name="machine_plan" valueReference="1200" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="machine plan U_m (what the MPC driver answers) [m/s2]">
      <Dimension start="63"/>
    </Float64>
    <Float64 name="alpha_plan" valueReference="1300" causality="output" variability="continuous" initial="calculated" description="authority sequence alpha_h,1..K-1 used [-]">
      <Dimension start="63"/>
    </Float64>
    <Float64 name="plan_init" valueReference="1400" causality="parameter" variability="fixed" start="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0" min="-1000.0" max="1000.0" unit="m/s2" description="plan_out before the first step (e.g. the equilibrium plan) [m/s2]">
      <Dimension start="63"/>
    </Float64>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="20" dependencies=""/>
    <Output valueReference="21" dependencies=""/>
    <Output valueReference="22" dependencies=""/>
    <Output valueReference="23" dependencies=""/>
    <Output valueReference="24" dependencies=""/>
    <Output valueReference="25" dependencies=""/>
    <Output valueReference="26" dependencies=""/>
    <Output valueReference="27" dependencies=""/>
    <Output valueReference="1100" dependencies=""/>
    <Output valueReference="1200" dependencies=""/>
    <Output valueReference="1300" dependencies=""/>
    <InitialUnknown valueReference="20" dependencies=""/>
    <InitialUnknown valueReference="21" dependencies=""/>
    <InitialUnknown valueReference="22" dependencies=""/>
    <InitialUnknown valueReference="23" dependencies=""/>
    <InitialUnknown valueReference="24" dependencies=""/>
    <InitialUnknown valueReference="25" dependencies="3 4 42"/>
    <InitialUnknown valueReference="26" dependencies=""/>
    <InitialUnknown valueReference="27" dependencies=""/>
    <InitialUnknown valueReference="1100" dependencies="41 1400"/>
    <InitialUnknown valueReference="1200" dependencies=""/>
    <InitialUnknown valueReference="1300" dependencies=""/>
  </ModelStructure>

</fmiModelDescription>
