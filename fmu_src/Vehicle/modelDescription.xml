<?xml version="1.0" encoding="UTF-8"?>
<!-- Vehicle (FMI 3.0). The FMI 2.0 description is derived from this file by
     hm_controller.fmu.build (arrays become scalars name[i], value references vr + i - 1); the
     build adds version (the package version) and fixedInternalStepSize (the start value of dt). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="Vehicle"
  description="Longitudinal vehicle: first-order actuator lag with acceleration limits, forward Euler, speed clipped at 0, optional drag and rolling resistance, fixed internal sub-steps (hmcacc; docs/simulation_loop.md step 6)"
  author="hmcacc"
  license="BSD-3-Clause"
  generationTool="hmcacc fmu build"
  instantiationToken="{7d0c1f6e-3b8a-4c51-9a2e-6f1d2b4c8e01}">

  <CoSimulation
    modelIdentifier="Vehicle"
    canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="1/m"><BaseUnit m="-1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors: refused calls, invalid values"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time [s]"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0" min="-1000" max="1000" unit="m/s2" description="commanded acceleration u [m/s2]"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="m" description="position x [m]"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" min="0" unit="m/s" description="speed v [m/s], never negative"/>
    <Float64 name="a" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="acceleration a [m/s2] (actuator state)"/>
    <Float64 name="dt" valueReference="10" causality="parameter" variability="fixed" start="0.1" min="1e-6" max="10" unit="s" description="step dt [s]; the communication step must be a multiple of it"/>
    <Float64 name="x0" valueReference="11" causality="parameter" variability="fixed" start="0.0" min="-1e9" max="1e9" unit="m" description="initial position [m]"/>
    <Float64 name="v0" valueReference="12" causality="parameter" variability="fixed" start="10.0" min="0" max="200" unit="m/s" description="initial speed [m/s]"/>
    <Float64 name="a0" valueReference="13" causality="parameter" variability="fixed" start="0.0" min="-1000" max="1000" unit="m/s2" description="initial acceleration [m/s2]"/>
    <Float64 name="tau_a" valueReference="14" causality="parameter" variability="fixed" start="0.0" min="0" max="100" unit="s" description="actuator time constant tau_a [s]; 0: the command acts in the same step; else at least dt/n_substeps"/>
    <Float64 name="a_min" valueReference="15" causality="parameter" variability="fixed" start="-8.0" max="0" unit="m/s2" description="lower acceleration limit [m/s2] (-1e9 or below: none)"/>
    <Float64 name="a_max" valueReference="16" causality="parameter" variability="fixed" start="4.0" min="0" unit="m/s2" description="upper acceleration limit [m/s2] (1e9 or above: none)"/>
    <Int32 name="n_substeps" valueReference="17" causality="parameter" variability="fixed" start="1" min="1" max="10000" description="fixed internal sub-steps per step dt [-]"/>
    <Float64 name="c_drag" valueReference="18" causality="parameter" variability="fixed" start="0" min="0" max="1" unit="1/m" description="aerodynamic drag 0.5 rho c_d A / m [1/m]: deceleration c_drag v^2 [m/s2]"/>
    <Float64 name="c_roll" valueReference="19" causality="parameter" variability="fixed" start="0" min="0" max="1" description="rolling resistance coefficient [-]: deceleration c_roll g [m/s2] while moving"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="11"/>
    <InitialUnknown valueReference="3" dependencies="12"/>
    <InitialUnknown valueReference="4" dependencies="13"/>
  </ModelStructure>

</fmiModelDescription>
