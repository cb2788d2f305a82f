<?xml version="1.0"?>
<!--
  Gust rejection: the 12.5 deg thesis case in JSBSim's MIL-F-8785C turbulence (FGWinds,
  turb-type 3) of severity index 3 ("moderate", probability of exceedance 1e-3) above
  2000 ft. The turbulence draws from JSBSim's generator, which pitchlab seeds from the run's
  seed at every engagement, so each seed is a different, repeatable gust history.
  The faults come on as in the thesis case.
-->
<runscript name="turbulence_12p5deg_aircraft">
  <description>12.5 deg step in moderate MIL-F-8785C turbulence at 3084 m, 100 KCAS, thesis faults.</description>
  <use aircraft="c172x" initialize="cruise_3084m_100kcas"/>
  <pitchlab plant="aircraft" design="thesis_12p5deg_aircraft"/>
  <run start="0.0" end="20.0" dt="0.0083333333333333">
    <property value="3">atmosphere/turb-type</property>
    <property value="3">atmosphere/turbulence/milspec/severity</property>
    <property value="25">atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps</property>
    <event name="pitch command">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="pitchlab/cmd/theta-deg" value="12.5"/>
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
