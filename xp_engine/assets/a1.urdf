<?xml version="1.0"?>
<!-- Unitree A1 for xp_engine, written by tools/make_a1_urdf.py (collision set "reference"). Primitive collision shapes only. Leg order FR, FL, RR, RL. -->
<robot name="a1">
  <link name="trunk">
    <inertial><origin xyz="0.012731 0.002186 0.000515" rpy="0 0 0"/><mass value="4.713"/><inertia ixx="0.01683993" ixy="8.3902e-05" ixz="0.000597679" iyy="0.056579028" iyz="2.5134e-05" izz="0.064713601"/></inertial>
    <collision><origin xyz="0.1 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.38 0.194 0.114"/></geometry></collision>
  </link>
  <link name="imu_link">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="imu_joint" type="fixed"><parent link="trunk"/><child link="imu_link"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="FR_hip">
    <inertial><origin xyz="-0.003311 -0.000635 3.1e-05" rpy="0 0 0"/><mass value="0.696"/><inertia ixx="0.000469246" ixy="9.409e-06" ixz="-3.42e-07" iyy="0.00080749" iyz="4.66e-07" izz="0.000552929"/></inertial>
  </link>
  <joint name="FR_hip_joint" type="revolute"><parent link="trunk"/><child link="FR_hip"/><origin xyz="0.183 -0.047 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.802851455917" upper="0.802851455917" effort="20.0" velocity="52.4"/></joint>
  <link name="FR_upper_shoulder">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="FR_hip_fixed" type="fixed"><parent link="FR_hip"/><child link="FR_upper_shoulder"/><origin xyz="0 -0.081 0" rpy="0 0 0"/></joint>
  <link name="FR_upper">
    <inertial><origin xyz="-0.003237 0.022327 -0.027326" rpy="0 0 0"/><mass value="1.013"/><inertia ixx="0.005529065" ixy="-4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="-2.2448e-05" izz="0.001367788"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.0245 0.034"/></geometry></collision>
  </link>
  <joint name="FR_upper_joint" type="revolute"><parent link="FR_hip"/><child link="FR_upper"/><origin xyz="0 -0.08505 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0471975512" upper="4.18879020479" effort="30.0" velocity="28.6"/></joint>
  <link name="FR_lower">
    <inertial><origin xyz="0.006435 0.0 -0.107388" rpy="0 0 0"/><mass value="0.166"/><inertia ixx="0.002997972" ixy="0.0" ixz="-0.000141163" iyy="0.003014022" iyz="0.0" izz="3.2426e-05"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.016 0.016"/></geometry></collision>
  </link>
  <joint name="FR_lower_joint" type="revolute"><parent link="FR_upper"/><child link="FR_lower"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.69653369433" upper="-0.916297857297" effort="30.0" velocity="28.6"/></joint>
  <link name="FR_toe">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.06"/><inertia ixx="9.6e-06" ixy="0.0" ixz="0.0" iyy="9.6e-06" iyz="0.0" izz="9.6e-06"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="FR_toe_fixed" type="fixed" dont_collapse="true"><parent link="FR_lower"/><child link="FR_toe"/><origin xyz="0 0 -0.2" rpy="0 0 0"/></joint>
  <link name="FL_hip">
    <inertial><origin xyz="-0.003311 0.000635 3.1e-05" rpy="0 0 0"/><mass value="0.696"/><inertia ixx="0.000469246" ixy="-9.409e-06" ixz="-3.42e-07" iyy="0.00080749" iyz="-4.66e-07" izz="0.000552929"/></inertial>
  </link>
  <joint name="FL_hip_joint" type="revolute"><parent link="trunk"/><child link="FL_hip"/><origin xyz="0.183 0.047 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.802851455917" upper="0.802851455917" effort="20.0" velocity="52.4"/></joint>
  <link name="FL_upper_shoulder">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="FL_hip_fixed" type="fixed"><parent link="FL_hip"/><child link="FL_upper_shoulder"/><origin xyz="0 0.081 0" rpy="0 0 0"/></joint>
  <link name="FL_upper">
    <inertial><origin xyz="-0.003237 -0.022327 -0.027326" rpy="0 0 0"/><mass value="1.013"/><inertia ixx="0.005529065" ixy="4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="2.2448e-05" izz="0.001367788"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.0245 0.034"/></geometry></collision>
  </link>
  <joint name="FL_upper_joint" type="revolute"><parent link="FL_hip"/><child link="FL_upper"/><origin xyz="0 0.08505 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0471975512" upper="4.18879020479" effort="30.0" velocity="28.6"/></joint>
  <link name="FL_lower">
    <inertial><origin xyz="0.006435 0.0 -0.107388" rpy="0 0 0"/><mass value="0.166"/><inertia ixx="0.002997972" ixy="0.0" ixz="-0.000141163" iyy="0.003014022" iyz="0.0" izz="3.2426e-05"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.016 0.016"/></geometry></collision>
  </link>
  <joint name="FL_lower_joint" type="revolute"><parent link="FL_upper"/><child link="FL_lower"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.69653369433" upper="-0.916297857297" effort="30.0" velocity="28.6"/></joint>
  <link name="FL_toe">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.06"/><inertia ixx="9.6e-06" ixy="0.0" ixz="0.0" iyy="9.6e-06" iyz="0.0" izz="9.6e-06"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="FL_toe_fixed" type="fixed" dont_collapse="true"><parent link="FL_lower"/><child link="FL_toe"/><origin xyz="0 0 -0.2" rpy="0 0 0"/></joint>
  <link name="RR_hip">
    <inertial><origin xyz="0.003311 -0.000635 3.1e-05" rpy="0 0 0"/><mass value="0.696"/><inertia ixx="0.000469246" ixy="-9.409e-06" ixz="3.42e-07" iyy="0.00080749" iyz="4.66e-07" izz="0.000552929"/></inertial>
  </link>
  <joint name="RR_hip_joint" type="revolute"><parent link="trunk"/><child link="RR_hip"/><origin xyz="-0.183 -0.047 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.802851455917" upper="0.802851455917" effort="20.0" velocity="52.4"/></joint>
  <link name="RR_upper_shoulder">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="RR_hip_fixed" type="fixed"><parent link="RR_hip"/><child link="RR_upper_shoulder"/><origin xyz="0 -0.081 0" rpy="0 0 0"/></joint>
  <link name="RR_upper">
    <inertial><origin xyz="-0.003237 0.022327 -0.027326" rpy="0 0 0"/><mass value="1.013"/><inertia ixx="0.005529065" ixy="-4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="-2.2448e-05" izz="0.001367788"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.0245 0.034"/></geometry></collision>
  </link>
  <joint name="RR_upper_joint" type="revolute"><parent link="RR_hip"/><child link="RR_upper"/><origin xyz="0 -0.08505 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0471975512" upper="4.18879020479" effort="30.0" velocity="28.6"/></joint>
  <link name="RR_lower">
    <inertial><origin xyz="0.006435 0.0 -0.107388" rpy="0 0 0"/><mass value="0.166"/><inertia ixx="0.002997972" ixy="0.0" ixz="-0.000141163" iyy="0.003014022" iyz="0.0" izz="3.2426e-05"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.016 0.016"/></geometry></collision>
  </link>
  <joint name="RR_lower_joint" type="revolute"><parent link="RR_upper"/><child link="RR_lower"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.69653369433" upper="-0.916297857297" effort="30.0" velocity="28.6"/></joint>
  <link name="RR_toe">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.06"/><inertia ixx="9.6e-06" ixy="0.0" ixz="0.0" iyy="9.6e-06" iyz="0.0" izz="9.6e-06"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RR_toe_fixed" type="fixed" dont_collapse="true"><parent link="RR_lower"/><child link="RR_toe"/><origin xyz="0 0 -0.2" rpy="0 0 0"/></joint>
  <link name="RL_hip">
    <inertial><origin xyz="0.003311 0.000635 3.1e-05" rpy="0 0 0"/><mass value="0.696"/><inertia ixx="0.000469246" ixy="9.409e-06" ixz="3.42e-07" iyy="0.00080749" iyz="-4.66e-07" izz="0.000552929"/></inertial>
  </link>
  <joint name="RL_hip_joint" type="revolute"><parent link="trunk"/><child link="RL_hip"/><origin xyz="-0.183 0.047 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.802851455917" upper="0.802851455917" effort="20.0" velocity="52.4"/></joint>
  <link name="RL_upper_shoulder">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="RL_hip_fixed" type="fixed"><parent link="RL_hip"/><child link="RL_upper_shoulder"/><origin xyz="0 0.081 0" rpy="0 0 0"/></joint>
  <link name="RL_upper">
    <inertial><origin xyz="-0.003237 -0.022327 -0.027326" rpy="0 0 0"/><mass value="1.013"/><inertia ixx="0.005529065" ixy="4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="2.2448e-05" izz="0.001367788"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.0245 0.034"/></geometry></collision>
  </link>
  <joint name="RL_upper_joint" type="revolute"><parent link="RL_hip"/><child link="RL_upper"/><origin xyz="0 0.08505 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0471975512" upper="4.18879020479" effort="30.0" velocity="28.6"/></joint>
  <link name="RL_lower">
    <inertial><origin xyz="0.006435 0.0 -0.107388" rpy="0 0 0"/><mass value="0.166"/><inertia ixx="0.002997972" ixy="0.0" ixz="-0.000141163" iyy="0.003014022" iyz="0.0" izz="3.2426e-05"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 1.57079632679 0"/><geometry><box size="0.2 0.016 0.016"/></geometry></collision>
  </link>
  <joint name="RL_lower_joint" type="revolute"><parent link="RL_upper"/><child link="RL_lower"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.69653369433" upper="-0.916297857297" effort="30.0" velocity="28.6"/></joint>
  <link name="RL_toe">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.06"/><inertia ixx="9.6e-06" ixy="0.0" ixz="0.0" iyy="9.6e-06" iyz="0.0" izz="9.6e-06"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RL_toe_fixed" type="fixed" dont_collapse="true"><parent link="RL_lower"/><child link="RL_toe"/><origin xyz="0 0 -0.2" rpy="0 0 0"/></joint>
</robot>
