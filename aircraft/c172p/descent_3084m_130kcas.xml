<?xml version="1.0"?>
<!-- c172p: wings level at 3084 m, 130 KCAS in a 5 deg descent: its entry for the 33 deg case. -->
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
