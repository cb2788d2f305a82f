<?xml version="1.0"?>
<!-- Wings-level cruise at 3084 m (10118 ft), the thesis's altitude, at 100 KCAS, engine running.
     pitchlab trims it (simulation/do_simple_trim) before the channel engages. -->
<initialize name="cruise_3084m_100kcas">
  <vc unit="KTS">        100.0  </vc>
  <latitude unit="DEG">   28.0  </latitude>
  <longitude unit="DEG"> -90.0  </longitude>
  <psi unit="DEG">        200.0  </psi>
  <altitude unit="M">    3084.0  </altitude>
  <phi unit="DEG">          0.0  </phi>
  <gamma unit="DEG">        0.0  </gamma>
  <running>                -1    </running>
</initialize>
