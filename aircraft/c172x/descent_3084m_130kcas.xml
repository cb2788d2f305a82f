<?xml version="1.0"?>
<!-- Wings level at 3084 m (10118 ft), the thesis's altitude, at 130 KCAS in a 5 deg descent,
     engine running: the entry for the 33 deg pitch command. c172x cannot trim level above
     about 105 KCAS at this altitude, and a 33 deg attitude bleeds speed at about 4 kt/s, so
     the entry is a shallow dive that buys time before the stall. pitchlab trims it
     (simulation/do_simple_trim) before the channel engages. -->
<initialize name="descent_3084m_130kcas">
  <vc unit="KTS">        130.0  </vc>
  <latitude unit="DEG">   28.0  </latitude>
  <longitude unit="DEG"> -90.0  </longitude>
  <psi unit="DEG">        200.0  </psi>
  <altitude unit="M">    3084.0  </altitude>
  <phi unit="DEG">          0.0  </phi>
  <gamma unit="DEG">       -5.0  </gamma>
  <running>                -1    </running>
</initialize>
