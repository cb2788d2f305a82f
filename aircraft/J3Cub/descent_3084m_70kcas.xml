<?xml version="1.0"?>
<!-- J3Cub: wings level at 3084 m, 70 KCAS in a 5 deg descent: its entry for the 33 deg case. -->
<initialize name="descent_3084m_70kcas">
  <vc unit="KTS">        70.0  </vc>
  <latitude unit="DEG">   28.0  </latitude>
  <longitude unit="DEG"> -90.0  </longitude>
  <psi unit="DEG">        200.0  </psi>
  <altitude unit="M">    3084.0  </altitude>
  <phi unit="DEG">          0.0  </phi>
  <gamma unit="DEG">       -5.0  </gamma>
  <running>                -1    </running>
</initialize>
