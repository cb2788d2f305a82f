<?xml version="1.0"?>
<!-- t6texan2: wings-level cruise at 3084 m, 150 KCAS, engines running; pitchlab trims it before the channel engages. -->
<initialize name="cruise_3084m_150kcas">
  <vc unit="KTS">        150.0  </vc>
  <latitude unit="DEG">   28.0  </latitude>
  <longitude unit="DEG"> -90.0  </longitude>
  <psi unit="DEG">        200.0  </psi>
  <altitude unit="M">    3084.0  </altitude>
  <phi unit="DEG">          0.0  </phi>
  <gamma unit="DEG">       0.0  </gamma>
  <running>                -1    </running>
</initialize>
