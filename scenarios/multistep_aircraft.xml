<?xml version="1.0"?>
<!--
  Multi-step command: 6 deg at 1 s, 12.5 deg at 6 s, 2 deg at 11 s, 8 deg at 16 s, end 21 s,
  with the temperature fault from 8 s and the noise fault from 13 s, so later steps are flown
  with a faulty gyro. Step metrics are those of the first step (fault-free); the RMSE covers
  every step.
-->
<runscript name="multistep_aircraft">
  <description>Four attitude steps (6, 12.5, 2, 8 deg) with the faults coming on between them, 3084 m, 100 KCAS.</description>
  <use aircraft="c172x" initialize="cruise_3084m_100kcas"/>
  <pitchlab plant="aircraft" design="thesis_12p5deg_aircraft"/>
  <run start="0.0" end="21.0" dt="0.0083333333333333">
    <event name="step 1">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="6.0"/>
    </event>
    <event name="step 2">
      <condition> simulation/sim-time-sec ge 6.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="12.5"/>
    </event>
    <event name="temperature fault on">
      <condition> simulation/sim-time-sec ge 8.0 </condition>
      <set name="pitchlab/fault/temperature-on" value="1"/>
    </event>
    <event name="step 3">
      <condition> simulation/sim-time-sec ge 11.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="2.0"/>
    </event>
    <event name="noise fault on">
      <condition> simulation/sim-time-sec ge 13.0 </condition>
      <set name="pitchlab/fault/noise-on" value="1"/>
    </event>
    <event name="step 4">
      <condition> simulation/sim-time-sec ge 16.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="8.0"/>
    </event>
  </run>
</runscript>
