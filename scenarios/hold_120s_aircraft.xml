<?xml version="1.0"?>
<!--
  Long hold: what integrating a faulty gyro does to the attitude. The gyro control unit
  integrates the measured pitch rate into the attitude it feeds back (gyro_placement
  "feedback"), so a rate error that the 11 s thesis cases hide becomes an attitude error that
  grows for as long as the hold lasts. A 5 deg attitude is commanded at 1 s (a gentle climb
  that c172x can sustain at 100 KCAS for two minutes); the temperature fault comes on at 10 s,
  the noise fault at 20 s, and the hold runs to 120 s. Compare theta_deg (true) with
  theta_meas_deg (what the loop believes) in the CSV.
-->
<runscript name="hold_120s_aircraft">
  <description>120 s hold of a 5 deg attitude with the temperature (10 s) and noise (20 s) faults, 3084 m, 100 KCAS.</description>
  <use aircraft="c172x" initialize="cruise_3084m_100kcas"/>
  <pitchlab plant="aircraft" design="thesis_12p5deg_aircraft"/>
  <run start="0.0" end="120.0" dt="0.0083333333333333">
    <event name="pitch command">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="5.0"/>
    </event>
    <event name="temperature fault on">
      <condition> simulation/sim-time-sec ge 10.0 </condition>
      <set name="pitchlab/fault/temperature-on" value="1"/>
    </event>
    <event name="noise fault on">
      <condition> simulation/sim-time-sec ge 20.0 </condition>
      <set name="pitchlab/fault/noise-on" value="1"/>
    </event>
  </run>
</runscript>
