<?xml version="1.0" encoding="UTF-8"?>
<!-- Leader (FMI 3.0). The FMI 2.0 description is derived from this file by
     hm_controller.fmu.build (arrays become scalars name[i], value references vr + i - 1); the
     build adds version (the package version) and fixedInternalStepSize (the start value of dt). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="Leader"
  description="Human-driven leader following a speed profile: constant (Case 1), sinusoid (Case 2), hard brake (Case 3) or a table; a_0(k) = (v_0(k+1) - v_0(k))/dt, x_0(k+1) = x_0(k) + dt v_0(k) (hmcacc; docs/simulation_loop.md step 7)"
  author="hmcacc"
  license="BSD-3-Clause"
  generationTool="hmcacc fmu build"
  instantiationToken="{3f9a2c71-8e4d-4b06-a5c3-1d7e9b2f6a02}">

  <CoSimulation
    modelIdentifier="Leader"
    canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <EnumerationType name="Profile" description="leader speed profile">
      <Item name="constant" value="0" description="constant speed (Case 1)"/>
      <Item name="sinusoid" value="1" description="sinusoid (Case 2)"/>
      <Item name="hard_brake" value="2" description="hard brake (Case 3)"/>
      <Item name="table" value="3" description="table, linear interpolation"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors: refused calls, invalid values"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="40" stepSize="0.1"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time [s]"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="leader position x_0 [m]"/>
    <Float64 name="v" valueReference="2" causality="output" variability="continuous" initial="calculated" min="0" unit="m/s" description="leader speed v_0 [m/s]"/>
    <Float64 name="a" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s2" description="leader acceleration a_0(k) = (v_0(k+1) - v_0(k))/dt [m/s2]"/>
    <Float64 name="dt" valueReference="10" causality="parameter" variability="fixed" start="0.1" min="1e-6" max="10" unit="s" description="step dt [s]; the communication step must be a multiple of it"/>
    <Enumeration name="profile" valueReference="11" causality="parameter" variability="fixed" declaredType="Profile" start="1" description="speed profile: 0 constant (Case 1), 1 sinusoid (Case 2), 2 hard brake (Case 3), 3 table"/>
    <Float64 name="v_c" valueReference="12" causality="parameter" variability="fixed" start="10.0" min="0" max="200" unit="m/s" description="cruise (initial) speed v_c [m/s]"/>
    <Float64 name="x0" valueReference="13" causality="parameter" variability="fixed" start="0" min="-1e9" max="1e9" unit="m" description="initial position [m]"/>
    <Float64 name="amplitude" valueReference="14" causality="parameter" variability="fixed" start="1.0" min="0" max="200" unit="m/s" description="sinusoid: speed amplitude A [m/s], at most v_c"/>
    <Float64 name="period" valueReference="15" causality="parameter" variability="fixed" start="18.0" min="1e-3" max="1e6" unit="s" description="sinusoid: period T [s]"/>
    <Float64 name="t_start" valueReference="16" causality="parameter" variability="fixed" start="5.0" min="0" max="1e9" unit="s" description="sinusoid: start of the oscillation [s]"/>
    <Float64 name="n_periods" valueReference="17" causality="parameter" variability="fixed" start="1000000000.0" min="1e-9" description="sinusoid: number of periods [-] (1e9 or above: until the end)"/>
    <Float64 name="t_brake" valueReference="18" causality="parameter" variability="fixed" start="5.0" min="0" max="1e9" unit="s" description="hard brake: start of braking [s]"/>
    <Float64 name="decel" valueReference="19" causality="parameter" variability="fixed" start="-6.0" min="-100" max="-1e-9" unit="m/s2" description="hard brake: deceleration [m/s2], negative"/>
    <Float64 name="v_end" valueReference="20" causality="parameter" variability="fixed" start="0.0" min="0" max="200" unit="m/s" description="hard brake: speed held after braking [m/s], at most v_c"/>
    <Int32 name="n_table" valueReference="21" causality="parameter" variability="fixed" start="2" min="2" max="64" description="table: number of points used [-]"/>
    <Boolean name="lead_in" valueReference="22" causality="parameter" variability="fixed" start="true" description="sinusoid: preceded by the lead-in half period v_c - (A/2) sin(2 pi s / T), 0 &lt;= s &lt; T/2 (the main sinusoid then starts at t_start + T/2)"/>
    <Float64 name="table_time" valueReference="100" causality="parameter" variability="fixed" start="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63" min="-1e9" max="1e9" unit="s" description="table: times [s], strictly increasing over the first n_table points">
      <Dimension start="64"/>
    </Float64>
    <Float64 name="table_speed" valueReference="200" causality="parameter" variability="fixed" start="10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10 10" min="0" max="200" unit="m/s" description="table: speeds [m/s] (linear interpolation, held beyond the ends)">
      <Dimension start="64"/>
    </Float64>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="1" dependencies="13"/>
    <InitialUnknown valueReference="2" dependencies="11 12 14 15 16 17 18 19 20 21 22 100 200"/>
    <InitialUnknown valueReference="3" dependencies="10 11 12 14 15 16 17 18 19 20 21 22 100 200"/>
  </ModelStructure>

</fmiModelDescription>
