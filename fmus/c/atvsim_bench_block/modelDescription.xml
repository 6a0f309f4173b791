<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="atvsim_bench_block"
  guid="{6a1f0c3e-5b7d-4e21-9c4a-7f3b2d8e1a05}"
  description="First-order lag dy/dt = (k*u - y)/T, explicit Euler over the communication step; y has no direct feedthrough from u"
  generationTool="atvsim fmus/native.py"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="atvsim_bench_block"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>

  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors and warnings"/>
    <Category name="logFmiCalls" description="A line per FMI call (only when enabled with fmi2SetDebugLogging)"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"
                    description="Input (an unconnected input is a unit step)">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"
                    initial="calculated" description="Output, the state of the lag">
      <Real/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"
                    initial="exact" description="Gain">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="T" valueReference="3" causality="parameter" variability="fixed"
                    initial="exact" description="Time constant">
      <Real unit="s" min="1e-12" start="1"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="y0" valueReference="4" causality="parameter" variability="fixed"
                    initial="exact" description="Initial value of y">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="5"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
