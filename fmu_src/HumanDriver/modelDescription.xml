<?xml version="1.0" encoding="UTF-8"?>
<!-- HumanDriver (FMI 3.0). The FMI 2.0 description is derived from this file by
     hm_controller.fmu.build (arrays become scalars name[i], value references vr + i - 1); the
     build adds version (the package version) and fixedInternalStepSize (the start value of dt). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="HumanDriver"
  description="Simulated driver with reaction delay: the paper's MPC human answering the machine's announced plan (Theorem 1, the Stackelberg follower) or IDM; the output after doStep(t_k) is the command of step k (hmcacc; docs/simulation_loop.md step 3)"
  author="hmcacc"
  license="BSD-3-Clause"
  generationTool="hmcacc fmu build"
  instantiationToken="{b52e8d40-6c1f-4e7a-9d38-2a0f5c7e1b03}">

  <CoSimulation
    modelIdentifier="HumanDriver"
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
    <EnumerationType name="DriverKind" description="driver model">
      <Item name="mpc" value="0" description="MPC human (Theorem 1)"/>
      <Item name="idm" value="1" description="intelligent driver model"/>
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
    <Float64 name="u" valueReference="20" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="driver command u(k) [m/s2]"/>
    <Boolean name="u_valid" valueReference="21" causality="output" variability="discrete" initial="calculated" description="false while the MPC human has no command yet (the controller then uses its own predicted reaction)"/>
    <Float64 name="gap" valueReference="22" causality="output" variability="continuous" initial="calculated" unit="m" description="gap perceived at this step [m]"/>
    <Float64 name="dt" valueReference="40" causality="parameter" variability="fixed" start="0.1" min="1e-06" max="10.0" unit="s" description="step dt [s]"/>
    <Enumeration name="kind" valueReference="41" causality="parameter" variability="fixed" declaredType="DriverKind" start="0" description="driver model: 0 MPC human (Theorem 1), 1 IDM"/>
    <Float64 name="reaction_delay" valueReference="42" causality="parameter" variability="fixed" start="0.8" min="0.0" max="100.0" unit="s" description="reaction delay tau_r [s]; r = round(tau_r/dt) steps (half to even), at most 254"/>
    <Float64 name="vehicle_length" valueReference="43" causality="parameter" variability="fixed" start="5.0" min="0.0" max="100.0" unit="m" description="vehicle length L [m]"/>
    <Int32 name="horizon" valueReference="44" causality="parameter" variability="fixed" start="30" min="2" max="64" description="horizon K of the machine plan answered (MPC human), at most 64"/>
    <Float64 name="human_q_v" valueReference="45" causality="parameter" variability="fixed" start="1.0" min="0.0" max="1000000000000.0" unit="s2/m2" description="MPC human: weight on dv [s2/m2]"/>
    <Float64 name="human_q_g" valueReference="46" causality="parameter" variability="fixed" start="0.1" min="0.0" max="1000000000000.0" unit="1/m2" description="MPC human: weight on the gap error [1/m2]"/>
    <Float64 name="human_r" valueReference="47" causality="parameter" variability="fixed" start="1.0" min="1e-12" max="1000000000000.0" unit="s4/m2" description="MPC human: weight on the own command [s4/m2]"/>
    <Float64 name="human_gap_ref" valueReference="48" causality="parameter" variability="fixed" start="14.0" min="0.0" max="1000000.0" unit="m" description="MPC human: desired gap g_h^ref [m]"/>
    <Float64 name="human_q_v_terminal" valueReference="49" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="s2/m2" description="MPC human: terminal weight on dv [s2/m2]; negative: equal to the running weight"/>
    <Float64 name="human_q_g_terminal" valueReference="50" causality="parameter" variability="fixed" start="-1.0" min="-1.0" max="1000000000000.0" unit="1/m2" description="MPC human: terminal weight on the gap error [1/m2]; negative: equal to the running weight"/>
    <Float64 name="idm_v0" valueReference="51" causality="parameter" variability="fixed" start="33.333333333333336" min="0.001" max="200.0" unit="m/s" description="IDM: desired speed [m/s]"/>
    <Float64 name="idm_T" valueReference="52" causality="parameter" variability="fixed" start="1.5" min="0.0" max="100.0" unit="s" description="IDM: time headway [s]"/>
    <Float64 name="idm_a" valueReference="53" causality="parameter" variability="fixed" start="1.0" min="1e-06" max="100.0" unit="m/s2" description="IDM: maximum acceleration [m/s2]"/>
    <Float64 name="idm_b" valueReference="54" causality="parameter" variability="fixed" start="2.0" min="1e-06" max="100.0" unit="m/s2" description="IDM: comfortable deceleration [m/s2]"/>
    <Float64 name="idm_s0" valueReference="55" causality="parameter" variability="fixed" start="2.0" min="0.0" max="1000.0" unit="m" description="IDM: standstill gap [m]"/>
    <Float64 name="idm_delta" valueReference="56" causality="parameter" variability="fixed" start="4.0" min="0.001" max="100.0" description="IDM: acceleration exponent [-]"/>
    <Float64 name="machine_plan" valueReference="1000" causality="input" variability="continuous" start="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0" min="-1000.0" max="1000.0" unit="m/s2" description="machine plan U_m = u_m,1..K-1 announced by the controller at the previous step [m/s2] (first K-1 entries used)">
      <Dimension start="63"/>
    </Float64>
    <Float64 name="alpha_plan" valueReference="1100" causality="input" variability="continuous" start="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0" min="0.0" max="1.0" description="authority sequence alpha_h,1..K-1 announced with it [-]">
      <Dimension start="63"/>
    </Float64>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="20" dependencies=""/>
    <Output valueReference="21" dependencies=""/>
    <Output valueReference="22" dependencies=""/>
    <InitialUnknown valueReference="20" dependencies=""/>
    <InitialUnknown valueReference="21" dependencies=""/>
    <InitialUnknown valueReference="22" dependencies="3 4 43"/>
  </ModelStructure>

</fmiModelDescription>
