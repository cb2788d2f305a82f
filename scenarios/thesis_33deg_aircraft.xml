<?xml version="1.0"?>
<!--
  Thesis case, 33 deg pitch attitude command, c172x trimmed at 3084 m, 130 KCAS, in a 5 deg descent.
  Timeline (pitchlab's reading of the thesis, docs/scenarios.md): the pitch command steps
  at 1.0 s; the temperature fault comes on at 5.0 s, the noise fault at 7.0 s, both stay on to the end.
-->
<runscript name="thesis_33deg_aircraft">
  <description>Thesis case, 33 deg pitch attitude command, c172x trimmed at 3084 m, 130 KCAS, in a 5 deg descent.</description>
  <use aircraft="c172x" initialize="descent_3084m_130kcas"/>
  <pitchlab plant="aircraft"/>
  <run start="0.0" end="11.0" dt="0.0083333333333333">
    <event name="pitch command">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="33.0"/>
    </event>
    <event name="temperature fault on">
      <condition> simulation/sim-time-sec ge 5.0 </condition>
      <set name="pitchlab/fault/temperature-on" value="1"/>
    </event>
    <event name="noise fault on">
      <condition> simulation/sim-time-sec ge 7.0 </condition>
      <set name="pitchlab/fault/noise-on" value="1"/>
    </event>
  </run>
</runscript>
