<?xml version="1.0" encoding="UTF-8"?>
<!-- NonlinearVehicle (FMI 3.0), an example vehicle with its own variable names (config.h). The FMI
     2.0 description is derived from this file by hm_controller.fmu.build; the build adds version
     and fixedInternalStepSize (the start value of step_size). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="NonlinearVehicle"
  description="Nonlinear longitudinal vehicle: powertrain/brake lag, traction, power and brake limits, aerodynamic drag, rolling resistance, road grade; forward Euler with a fixed internal step"
  author="hmcacc"
  license="BSD-3-Clause"
  generationTool="hmcacc fmu build"
  instantiationToken="{3f6b2a91-8c4d-4e7a-b1f0-5d9e2c7a4b63}">

  <CoSimulation
    modelIdentifier="NonlinearVehicle"
    canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="kg/m3"><BaseUnit kg="1" m="-3"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors: refused calls, invalid values"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time [s]"/>
    <Float64 name="accel_request" valueReference="1" causality="input" variability="continuous" start="0" min="-1000" max="1000" unit="m/s2" description="requested acceleration [m/s2]"/>
    <Float64 name="s" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="m" description="travelled distance [m]"/>
    <Float64 name="vel" valueReference="3" causality="output" variability="continuous" initial="calculated" min="0" unit="m/s" description="speed [m/s], never negative"/>
    <Float64 name="acc_long" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="longitudinal acceleration [m/s2], net of the road loads"/>
    <Float64 name="step_size" valueReference="10" causality="parameter" variability="fixed" start="0.01" min="1e-6" max="10" unit="s" description="internal step [s]; the communication step must be a multiple of it"/>
    <Float64 name="s_init" valueReference="11" causality="parameter" variability="fixed" start="0" min="-1e9" max="1e9" unit="m" description="initial distance [m]"/>
    <Float64 name="vel_init" valueReference="12" causality="parameter" variability="fixed" start="10" min="0" max="200" unit="m/s" description="initial speed [m/s]"/>
    <Float64 name="mass" valueReference="13" causality="parameter" variability="fixed" start="1500" min="1" max="1e6" unit="kg" description="vehicle mass [kg]"/>
    <Float64 name="cd_area" valueReference="14" causality="parameter" variability="fixed" start="0.7" min="0" max="100" unit="m2" description="drag coefficient times frontal area [m2]"/>
    <Float64 name="air_density" valueReference="15" causality="parameter" variability="fixed" start="1.2" min="0" max="10" unit="kg/m3" description="air density [kg/m3]"/>
    <Float64 name="c_rr" valueReference="16" causality="parameter" variability="fixed" start="0.01" min="0" max="1" description="rolling resistance coefficient [-]"/>
    <Float64 name="tau_pt" valueReference="17" causality="parameter" variability="fixed" start="0.3" min="0" max="100" unit="s" description="powertrain/brake time constant [s]; 0 or at least step_size"/>
    <Float64 name="a_brake_max" valueReference="18" causality="parameter" variability="fixed" start="8" min="1e-3" max="1000" unit="m/s2" description="largest braking deceleration [m/s2]"/>
    <Float64 name="a_trac_max" valueReference="19" causality="parameter" variability="fixed" start="4" min="1e-3" max="1000" unit="m/s2" description="largest traction acceleration [m/s2]"/>
    <Float64 name="power_max" valueReference="20" causality="parameter" variability="fixed" start="100000" min="1" unit="W" description="largest traction power [W] (1e9 or above: none)"/>
    <Float64 name="grade" valueReference="21" causality="parameter" variability="fixed" start="0" min="-0.5" max="0.5" description="road grade rise/run [-] (0.04: 4 % uphill)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="11"/>
    <InitialUnknown valueReference="3" dependencies="12"/>
    <InitialUnknown valueReference="4" dependencies="12 13 14 15 16 21"/>
  </ModelStructure>

</fmiModelDescription>
