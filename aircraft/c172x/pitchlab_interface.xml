<?xml version="1.0"?>
<!--
  The property nodes pitchlab's channel reads and writes. pitchlab/jsbsim_properties.py
  holds the same names; a scenario script's <set> elements drive the cmd and fault nodes.
-->
<system name="pitchlab interface">
  <!-- written by pitchlab's DC servo every frame: elevator deflection about the trim
       deflection, rad, JSBSim sign (positive = trailing edge down = nose down) -->
  <property value="0"> pitchlab/servo/elevator-delta-rad </property>

  <!-- driven by scenario scripts -->
  <property value="0"> pitchlab/cmd/theta-deg </property>             <!-- pitch attitude command, deg -->
  <property value="0"> pitchlab/fault/temperature-on </property>      <!-- 1: gyro at ambient (+ offset) -->
  <property value="0"> pitchlab/fault/temperature-offset-K </property> <!-- added to ambient, K -->
  <property value="0"> pitchlab/fault/noise-on </property>            <!-- 1: gyro noise on -->
  <property value="1"> pitchlab/fault/noise-scale </property>         <!-- noise severity multiplier -->
</system>
