<?xml version="1.0"?>
<!-- pa28: wings-level cruise at 300 m, 90 KCAS, engines running; pitchlab trims it before the channel engages. -->
<initialize name="cruise_300m_90kcas">
  <vc unit="KTS">        90.0  </vc>
  <latitude unit="DEG">   28.0  </latitude>
  <longitude unit="DEG"> -90.0  </longitude>
  <psi unit="DEG">        200.0  </psi>
  <altitude unit="M">    300.0  </altitude>
  <phi unit="DEG">          0.0  </phi>
  <gamma unit="DEG">       0.0  </gamma>
  <running>                -1    </running>
</initialize>
