"""A small hand-written ASF/AMC pair in the CMU layout (a copy of the one in
tests/data/test_asf_amc.py, so this suite does not depend on another test module)."""

MINI_ASF = """\
# test skeleton
:version 1.10
:name mini
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
   a skeleton for tests
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name hipjoint
     direction 0 -1 0
     length 2
     axis 0 0 0  XYZ
  end
  begin
     id 2
     name thorax
     direction 0 1 0
     length 6
     axis 0 0 0  XYZ
    dof rx ry rz
    limits (-20.0 45.0)
           (-30.0 30.0)
           (-30.0 30.0)
  end
  begin
     id 3
     name rclavicle
     direction -0.98 0.17 0.1
     length 3.3
     axis 0 0 0  XYZ
    dof ry rz
    limits (-10.0 20.0)
           (-20.0 0.0)
  end
  begin
     id 4
     name rhumerus
     direction -1 0 0
     length 5.5
     axis -180 30 90  XYZ
    dof rx ry rz
    limits (-90.0 60.0)
           (-90.0 90.0)
           (-90.0 90.0)
  end
  begin
     id 5
     name rradius
     direction -1 0 0
     length 2.5
     axis -180 30 90  XYZ
    dof rx
    limits (-10.0 170.0)
  end
  begin
     id 6
     name rwrist
     direction -1 0 0
     length 1.2
     axis 0 -90 -90  XYZ
    dof ry
    limits (-180.0 0.0)
  end
  begin
     id 7
     name lclavicle
     direction 0.98 0.15 0.06
     length 3.5
     axis 0 0 0  XYZ
    dof ry rz
    limits (-20.0 10.0)
           (0.0 20.0)
  end
  begin
     id 8
     name lhumerus
     direction 1 0 0
     length 5.4
     axis 180 -30 -90  XYZ
    dof rx ry rz
    limits (-60.0 90.0)
           (-90.0 90.0)
           (-90.0 90.0)
  end
  begin
     id 9
     name lradius
     direction 1 0 0
     length 2.4
     axis 180 -30 -90  XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root hipjoint thorax
    thorax rclavicle lclavicle
    rclavicle rhumerus
    rhumerus rradius
    rradius rwrist
    lclavicle lhumerus
    lhumerus lradius
  end
"""

MINI_AMC = """\
#!OML:ASF mini.asf
:FULLY-SPECIFIED
:DEGREES
1
root 1.5 16.0 -15.0 10.0 -5.0 2.5
thorax -2.0 3.0 4.0
rclavicle 1.0 -2.0
rhumerus -50.0 7.5 -76.0
rradius 24.5
rwrist -18.0
lclavicle 0.5 1.5
lhumerus -56.0 -2.5 87.5
lradius 32.0
2
root 1.6 16.1 -15.1 11.0 -5.5 3.0
thorax -2.5 3.5 4.5
rclavicle 1.5 -2.5
rhumerus -51.0 8.5 -75.0
rradius 25.5
rwrist -17.0
lclavicle 0.0 2.0
lhumerus -55.0 -3.5 86.5
lradius 33.0
3
root 1.7 16.2 -15.2 12.0 -6.0 3.5
thorax -3.0 4.0 5.0
rclavicle 2.0 -3.0
rhumerus -52.0 9.5 -74.0
rradius 26.5
rwrist -16.0
lclavicle -0.5 2.5
lhumerus -54.0 -4.5 85.5
lradius 34.0
"""
