<?xml version="1.0"?>
<!--
  My first scenario (pitchlab init): a 5 deg pitch attitude step on my_c172p trimmed at
  3084 m and 100 KCAS; the gyro's temperature fault comes on at 5 s and its noise at 7 s.
-->
<runscript name="my_step_aircraft">
  <description>A 5 deg pitch attitude step on my_c172p at 3084 m and 100 KCAS, with the gyro faults.</description>
  <use aircraft="my_c172p" initialize="cruise_3084m_100kcas"/>
  <pitchlab plant="aircraft"/>
  <run start="0.0" end="10.0" dt="0.0083333333333333">
    <event name="pitch command">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="5.0"/>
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
