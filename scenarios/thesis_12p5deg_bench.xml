<?xml version="1.0"?>
<!--
  Thesis case, 12.5 deg pitch command on the servo bench at 3084 m.
  Timeline (pitchlab's reading of the thesis, docs/scenarios.md): the pitch command steps
  at 0.0 s; the temperature fault comes on at 2.0 s, the noise fault at 3.0 s, both stay on to the end.
-->
<runscript name="thesis_12p5deg_bench">
  <description>Thesis case, 12.5 deg pitch command on the servo bench at 3084 m.</description>
  <use aircraft="c172x" initialize="cruise_3084m_100kcas"/>
  <pitchlab plant="bench"/>
  <run start="0.0" end="5.0" dt="0.001">
    <event name="pitch command">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="12.5"/>
    </event>
    <event name="temperature fault on">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="pitchlab/fault/temperature-on" value="1"/>
    </event>
    <event name="noise fault on">
      <condition> simulation/sim-time-sec ge 3.0 </condition>
      <set name="pitchlab/fault/noise-on" value="1"/>
    </event>
  </run>
</runscript>
