<?xml version="1.0"?>
<!--
  LEAP hand, right (Shaw, Agarwal, Pathak: "LEAP Hand: Low-Cost, Efficient, and
  Anthropomorphic Hand for Robot Learning", RSS 2023), as fingerplan plans with it:
  four four-joint fingers (index, middle, ring, thumb), box collision shapes, and a
  fingertip sphere of 11 mm radius on each distal link (frames if_tip, mf_tip, rf_tip,
  th_tip); the visual shapes are the collision shapes. Written for fingerplan
  (robots/leap_hand_right.urdf); no mesh is used.

  Where each number comes from:
  - Joint placements (origin xyz, rpy), axes, position limits, effort (0.95 N m) and
    velocity (8.48 rad/s): the LEAP hand authors' URDF, leap-hand/LEAP_Hand_Sim,
    assets/leap_hand/robot.urdf (commit 150bc3d), joint by joint: their joints 1, 0, 2, 3
    are if_mcp, if_rot, if_pip, if_dip here; 5, 4, 6, 7 the middle finger's; 9, 8, 10, 11
    the ring finger's; 12-15 th_cmc, th_axl, th_mcp, th_ipl. Link frames are theirs.
  - Link masses, centres of mass, inertias and the collision boxes: MuJoCo Menagerie,
    leap_hand/right_hand.xml (google-deepmind/mujoco_menagerie, commit 4035abd), body by
    body (if_bs, if_px, if_md, if_ds, ..., th_mp, th_bs, th_px, th_ds; the palm); its
    principal inertias turned into the link frame. Its body frames agree with the joint
    placements above to 0.11 mm and 2e-5 rad (its numbers are rounded). Its thumb ranges
    differ from LEAP_Hand_Sim's (th_axl -0.349..2.094, th_mcp -0.47..2.443 there): the
    authors' are used.
  - Fingertip spheres: the authors' fingertip meshes (fingertip.stl, thumb_fingertip.stl)
    are 21 mm wide, 35 mm tall and end in a rounded cap; the sphere is the largest that
    fits their width, touching the end: 11 mm radius, centred 0.0385 m (thumb 0.0511 m)
    along the distal link's -y and in its mid-plane. It replaces the mesh (fingerplan
    takes sphere fingertips). Over the cap the true surface lies outside the sphere by up
    to 4 mm at the corners of the tip's height, so a contact on the pad of the real
    fingertip is modelled at that pad's middle.

  Both sources are published under the MIT licence:

  Copyright 2023 Ananye Agarwal

  Permission is hereby granted, free of charge, to any person obtaining a copy of this
  software and associated documentation files (the "Software"), to deal in the Software
  without restriction, including without limitation the rights to use, copy, modify,
  merge, publish, distribute, sublicense, and/or sell copies of the Software, and to
  permit persons to whom the Software is furnished to do so, subject to the following
  conditions:

  The above copyright notice and this permission notice shall be included in all copies
  or substantial portions of the Software.

  THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED,
  INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A
  PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT
  HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF
  CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT OF OR IN CONNECTION WITH THE SOFTWARE OR
  THE USE OR OTHER DEALINGS IN THE SOFTWARE.
-->
<robot name="leap_hand_right">
  <link name="palm">
    <inertial><origin xyz="-0.049542 -0.042914 -0.010227" rpy="0 0 0"/><mass value="0.237"/><inertia ixx="0.00029351" ixy="-3.5625e-05" ixz="-4.39422e-07" iyy="0.00019217" iyz="-6.2469e-06" izz="0.00040716"/></inertial>
    <visual><origin xyz="-0.009 0.008 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></visual>
    <collision><origin xyz="-0.009 0.008 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <visual><origin xyz="-0.009 -0.037 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></visual>
    <collision><origin xyz="-0.009 -0.037 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <visual><origin xyz="-0.009 -0.082 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></visual>
    <collision><origin xyz="-0.009 -0.082 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <visual><origin xyz="-0.066 -0.078 -0.0115" rpy="0 0 -0.296699185"/><geometry><box size="0.058 0.02 0.046"/></geometry></visual>
    <collision><origin xyz="-0.066 -0.078 -0.0115" rpy="0 0 -0.296699185"/><geometry><box size="0.058 0.02 0.046"/></geometry></collision>
    <visual><origin xyz="-0.03 -0.035 -0.003" rpy="0 0 0"/><geometry><box size="0.02 0.12 0.03"/></geometry></visual>
    <collision><origin xyz="-0.03 -0.035 -0.003" rpy="0 0 0"/><geometry><box size="0.02 0.12 0.03"/></geometry></collision>
    <visual><origin xyz="-0.032 -0.035 -0.024" rpy="0 0.784998851 0"/><geometry><box size="0.01 0.12 0.02"/></geometry></visual>
    <collision><origin xyz="-0.032 -0.035 -0.024" rpy="0 0.784998851 0"/><geometry><box size="0.01 0.12 0.02"/></geometry></collision>
    <visual><origin xyz="-0.048 -0.033 -0.0115" rpy="0 0 0"/><geometry><box size="0.024 0.116 0.046"/></geometry></visual>
    <collision><origin xyz="-0.048 -0.033 -0.0115" rpy="0 0 0"/><geometry><box size="0.024 0.116 0.046"/></geometry></collision>
    <visual><origin xyz="-0.078 -0.053 -0.0115" rpy="0 0 0"/><geometry><box size="0.044 0.052 0.046"/></geometry></visual>
    <collision><origin xyz="-0.078 -0.053 -0.0115" rpy="0 0 0"/><geometry><box size="0.044 0.052 0.046"/></geometry></collision>
    <visual><origin xyz="-0.098 -0.009 -0.006" rpy="0 0 0"/><geometry><box size="0.004 0.036 0.034"/></geometry></visual>
    <collision><origin xyz="-0.098 -0.009 -0.006" rpy="0 0 0"/><geometry><box size="0.004 0.036 0.034"/></geometry></collision>
    <visual><origin xyz="-0.078 -0.003 0.01" rpy="0 0 0"/><geometry><box size="0.044 0.056 0.004"/></geometry></visual>
    <collision><origin xyz="-0.078 -0.003 0.01" rpy="0 0 0"/><geometry><box size="0.044 0.056 0.004"/></geometry></collision>
  </link>
  <link name="if_bs">
    <inertial><origin xyz="-0.022516 0.033882 0.016359" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="1.316e-05" ixy="4.266e-06" ixz="5.07074e-07" iyy="1.0301e-05" iyz="-1.61577e-07" izz="1.74e-05"/></inertial>
    <visual><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></visual>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <visual><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></visual>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></visual>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></visual>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
    <visual><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
  </link>
  <joint name="if_mcp" type="revolute"><parent link="palm"/><child link="if_bs"/><origin xyz="-0.00709524965286 0.0230577561349 -0.0187224035785" rpy="1.57079632679 1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/></joint>
  <link name="if_px">
    <inertial><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.0933e-06" ixy="0" ixz="0" iyy="4.3733e-06" iyz="0" izz="4.8853e-06"/></inertial>
    <visual><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <joint name="if_rot" type="revolute"><parent link="if_bs"/><child link="if_px"/><origin xyz="-0.0122 0.0381 0.0145" rpy="-1.57079632679 -1.00652126608e-15 1.57079632679"/><axis xyz="0 0 -1"/><limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/></joint>
  <link name="if_md">
    <inertial><origin xyz="0.0054215 -0.029148 0.015" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="7.6758e-06" ixy="1.17391e-06" ixz="0" iyy="5.9994e-06" iyz="0" izz="8.1598e-06"/></inertial>
    <visual><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></visual>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
    <visual><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></visual>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
  </link>
  <joint name="if_pip" type="revolute"><parent link="if_px"/><child link="if_md"/><origin xyz="0.015 0.0143 -0.013" rpy="1.57079632679 -1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/></joint>
  <link name="if_ds">
    <inertial><origin xyz="-0.0008794 -0.027019 0.014594" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="3.7111e-06" ixy="-1.2456e-07" ixz="-1.25904e-09" iyy="1.6595e-06" iyz="-1.49517e-08" izz="3.0238e-06"/></inertial>
    <visual><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <visual><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
  </link>
  <joint name="if_dip" type="revolute"><parent link="if_md"/><child link="if_ds"/><origin xyz="-4.08805824956e-09 -0.0361000042104 0.0002" rpy="4.59350294251e-17 -2.87300719145e-16 4.43954810539e-32"/><axis xyz="0 0 -1"/><limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/></joint>
  <link name="mf_bs">
    <inertial><origin xyz="-0.022516 0.033882 0.016359" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="1.316e-05" ixy="4.266e-06" ixz="5.07074e-07" iyy="1.0301e-05" iyz="-1.61577e-07" izz="1.74e-05"/></inertial>
    <visual><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></visual>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <visual><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></visual>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></visual>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></visual>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
    <visual><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
  </link>
  <joint name="mf_mcp" type="revolute"><parent link="palm"/><child link="mf_bs"/><origin xyz="-0.00709524965286 -0.0223922438651 -0.0187224035785" rpy="1.57079632679 1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/></joint>
  <link name="mf_px">
    <inertial><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.0933e-06" ixy="0" ixz="0" iyy="4.3733e-06" iyz="0" izz="4.8853e-06"/></inertial>
    <visual><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <joint name="mf_rot" type="revolute"><parent link="mf_bs"/><child link="mf_px"/><origin xyz="-0.0122 0.0381 0.0145" rpy="-1.57079632679 -1.00652127601e-15 1.57079632679"/><axis xyz="0 0 -1"/><limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/></joint>
  <link name="mf_md">
    <inertial><origin xyz="0.0054215 -0.029148 0.015" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="7.6758e-06" ixy="1.17391e-06" ixz="0" iyy="5.9994e-06" iyz="0" izz="8.1598e-06"/></inertial>
    <visual><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></visual>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
    <visual><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></visual>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
  </link>
  <joint name="mf_pip" type="revolute"><parent link="mf_px"/><child link="mf_md"/><origin xyz="0.015 0.0143 -0.013" rpy="1.57079632679 -1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/></joint>
  <link name="mf_ds">
    <inertial><origin xyz="-0.0008794 -0.027019 0.014594" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="3.7111e-06" ixy="-1.2456e-07" ixz="-1.25904e-09" iyy="1.6595e-06" iyz="-1.49517e-08" izz="3.0238e-06"/></inertial>
    <visual><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <visual><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
  </link>
  <joint name="mf_dip" type="revolute"><parent link="mf_md"/><child link="mf_ds"/><origin xyz="1.00613961607e-16 -0.0361 0.0002" rpy="4.59350294251e-17 -2.87300719145e-16 1.44081832165e-31"/><axis xyz="0 0 -1"/><limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/></joint>
  <link name="rf_bs">
    <inertial><origin xyz="-0.022516 0.033882 0.016359" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="1.316e-05" ixy="4.266e-06" ixz="5.07074e-07" iyy="1.0301e-05" iyz="-1.61577e-07" izz="1.74e-05"/></inertial>
    <visual><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></visual>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <visual><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></visual>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></visual>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <visual><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></visual>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
    <visual><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.005 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
  </link>
  <joint name="rf_mcp" type="revolute"><parent link="palm"/><child link="rf_bs"/><origin xyz="-0.00709524544264 -0.0678422438651 -0.0187224076664" rpy="1.57079632679 1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/></joint>
  <link name="rf_px">
    <inertial><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.0933e-06" ixy="0" ixz="0" iyy="4.3733e-06" iyz="0" izz="4.8853e-06"/></inertial>
    <visual><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <joint name="rf_rot" type="revolute"><parent link="rf_bs"/><child link="rf_px"/><origin xyz="-0.0122 0.0381 0.0145" rpy="-1.57079632679 -1.00652126608e-15 1.57079632679"/><axis xyz="0 0 -1"/><limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/></joint>
  <link name="rf_md">
    <inertial><origin xyz="0.0054215 -0.029148 0.015" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="7.6758e-06" ixy="1.17391e-06" ixz="0" iyy="5.9994e-06" iyz="0" izz="8.1598e-06"/></inertial>
    <visual><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></visual>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
    <visual><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></visual>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></visual>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
  </link>
  <joint name="rf_pip" type="revolute"><parent link="rf_px"/><child link="rf_md"/><origin xyz="0.015 0.0143 -0.013" rpy="1.57079632679 -1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/></joint>
  <link name="rf_ds">
    <inertial><origin xyz="-0.0008794 -0.027019 0.014594" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="3.7111e-06" ixy="-1.2456e-07" ixz="-1.25904e-09" iyy="1.6595e-06" iyz="-1.49517e-08" izz="3.0238e-06"/></inertial>
    <visual><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <visual><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 0.03" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></visual>
    <collision><origin xyz="0 -0.006 -0.001" rpy="0 0 0"/><geometry><box size="0.014 0.022 0.004"/></geometry></collision>
  </link>
  <joint name="rf_dip" type="revolute"><parent link="rf_md"/><child link="rf_ds"/><origin xyz="9.71445146547e-17 -0.0361 0.0002" rpy="4.59350294251e-17 -2.87300719145e-16 1.55654116076e-32"/><axis xyz="0 0 -1"/><limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/></joint>
  <link name="th_mp">
    <inertial><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.0933e-06" ixy="0" ixz="0" iyy="4.3733e-06" iyz="0" izz="4.8853e-06"/></inertial>
    <visual><origin xyz="-0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></visual>
    <collision><origin xyz="-0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <joint name="th_cmc" type="revolute"><parent link="palm"/><child link="th_mp"/><origin xyz="-0.0693952496529 -0.0012422438651 -0.0216224035785" rpy="-8.23817664649e-17 1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.349" upper="2.094" effort="0.95" velocity="8.48"/></joint>
  <link name="th_bs">
    <inertial><origin xyz="0 0 -0.0070806" rpy="0 0 0"/><mass value="0.003"/><inertia ixx="6.1932e-07" ixy="0" ixz="0" iyy="2.1516e-07" iyz="0" izz="5.351e-07"/></inertial>
    <visual><origin xyz="0 0 -0.0015" rpy="0 0 0"/><geometry><box size="0.018 0.033 0.004"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0015" rpy="0 0 0"/><geometry><box size="0.018 0.033 0.004"/></geometry></collision>
    <visual><origin xyz="0 -0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></visual>
    <collision><origin xyz="0 -0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></collision>
    <visual><origin xyz="0 0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></visual>
    <collision><origin xyz="0 0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></collision>
  </link>
  <joint name="th_axl" type="revolute"><parent link="th_mp"/><child link="th_bs"/><origin xyz="-2.77555756156e-17 0.0143 -0.013" rpy="1.57079632679 -1.57079632679 0"/><axis xyz="0 0 -1"/><limit lower="-0.47" upper="2.443" effort="0.95" velocity="8.48"/></joint>
  <link name="th_px">
    <inertial><origin xyz="-0.0020593 0.015912 -0.013733" rpy="0 0 0"/><mass value="0.038"/><inertia ixx="9.8139e-06" ixy="1.24233e-07" ixz="1.6252e-07" iyy="4.365e-06" iyz="3.02553e-08" izz="9.3807e-06"/></inertial>
    <visual><origin xyz="0 0.0105 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.04 0.024"/></geometry></visual>
    <collision><origin xyz="0 0.0105 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.04 0.024"/></geometry></collision>
    <visual><origin xyz="0 0.031 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.032"/></geometry></visual>
    <collision><origin xyz="0 0.031 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.032"/></geometry></collision>
    <visual><origin xyz="0 0.042 0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.042 0.001" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="0 0.042 -0.029" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></visual>
    <collision><origin xyz="0 0.042 -0.029" rpy="0 0 0"/><geometry><box size="0.014 0.02 0.004"/></geometry></collision>
    <visual><origin xyz="-0.0135 0.0175 -0.011656" rpy="0 0 0"/><geometry><box size="0.01 0.024 0.018"/></geometry></visual>
    <collision><origin xyz="-0.0135 0.0175 -0.011656" rpy="0 0 0"/><geometry><box size="0.01 0.024 0.018"/></geometry></collision>
  </link>
  <joint name="th_mcp" type="revolute"><parent link="th_bs"/><child link="th_px"/><origin xyz="0 0.0145 -0.017" rpy="-1.57079632679 1.60501984433e-46 -1.97215226305e-31"/><axis xyz="0 0 -1"/><limit lower="-1.2" upper="1.9" effort="0.95" velocity="8.48"/></joint>
  <link name="th_ds">
    <inertial><origin xyz="0.00096191 -0.024203 -0.014419" rpy="0 0 0"/><mass value="0.049"/><inertia ixx="2.048e-05" ixy="-1.0093e-06" ixz="-2.05991e-07" iyy="4.7784e-06" iyz="9.73385e-08" izz="2.0716e-05"/></inertial>
    <visual><origin xyz="0 -0.0085 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.036 0.024"/></geometry></visual>
    <collision><origin xyz="0 -0.0085 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.036 0.024"/></geometry></collision>
    <visual><origin xyz="0 -0.029 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0.029 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.03"/></geometry></collision>
    <visual><origin xyz="0.015 -0.0175 -0.0115" rpy="0 0 0"/><geometry><box size="0.008 0.024 0.018"/></geometry></visual>
    <collision><origin xyz="0.015 -0.0175 -0.0115" rpy="0 0 0"/><geometry><box size="0.008 0.024 0.018"/></geometry></collision>
  </link>
  <joint name="th_ipl" type="revolute"><parent link="th_px"/><child link="th_ds"/><origin xyz="-1.2490009027e-16 0.0466 0.0002" rpy="1.50639584915e-44 5.42341872339e-31 3.14159265359"/><axis xyz="0 0 -1"/><limit lower="-1.34" upper="1.88" effort="0.95" velocity="8.48"/></joint>
  <link name="if_tip"><visual><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></visual><collision><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></collision></link>
  <joint name="if_tip_joint" type="fixed"><parent link="if_ds"/><child link="if_tip"/><origin xyz="-0.0005 -0.0385 0.0145" rpy="0 0 0"/></joint>
  <link name="mf_tip"><visual><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></visual><collision><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></collision></link>
  <joint name="mf_tip_joint" type="fixed"><parent link="mf_ds"/><child link="mf_tip"/><origin xyz="-0.0005 -0.0385 0.0145" rpy="0 0 0"/></joint>
  <link name="rf_tip"><visual><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></visual><collision><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></collision></link>
  <joint name="rf_tip_joint" type="fixed"><parent link="rf_ds"/><child link="rf_tip"/><origin xyz="-0.0005 -0.0385 0.0145" rpy="0 0 0"/></joint>
  <link name="th_tip"><visual><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></visual><collision><origin xyz="0 0 0"/><geometry><sphere radius="0.011"/></geometry></collision></link>
  <joint name="th_tip_joint" type="fixed"><parent link="th_ds"/><child link="th_tip"/><origin xyz="-0.0005 -0.0511 -0.0145" rpy="0 0 0"/></joint>
</robot>
