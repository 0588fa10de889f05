<?xml version="1.0"?>
<robot name="test_scara">
<link name="base"><inertial><mass value="50"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<link name="upper_arm"><inertial><origin xyz="0.22 0.0 0.05" rpy="0 0 0"/><mass value="10.0"/><inertia ixx="0.27999999999999997" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.4"/></inertial></link>
<link name="forearm"><inertial><origin xyz="0.14 0.0 -0.02" rpy="1.5707963267948966 0 0"/><mass value="6.0"/><inertia ixx="0.63" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.9"/></inertial></link>
<joint name="shoulder" type="revolute"><parent link="base"/><child link="upper_arm"/><origin xyz="0.1 0.2 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.0" upper="2.1" effort="100" velocity="1"/></joint>
<joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/><origin xyz="0.5 0 0.1" rpy="0 0 0.0"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.4" effort="100" velocity="1"/></joint>
<link name="wrist"><inertial><origin xyz="0.0 0.0 -0.02" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.0014" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.002"/></inertial></link>
<link name="quill"><inertial><origin xyz="0.001 0.0 -0.1" rpy="0 0 0"/><mass value="1.5"/><inertia ixx="0.006999999999999999" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.01"/></inertial></link>
<joint name="wrist_roll" type="revolute"><parent link="forearm"/><child link="wrist"/><origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-4.0" upper="4.0" effort="100" velocity="1"/></joint>
<joint name="quill_z" type="prismatic"><parent link="wrist"/><child link="quill"/><origin xyz="0 0 -0.05" rpy="0 0 0"/><axis xyz="0 0 -1"/><limit lower="-0.15" upper="0.0" effort="100" velocity="inf"/></joint>
<link name="tool0"/>
<joint name="flange" type="fixed"><parent link="quill"/><child link="tool0"/><origin xyz="0 0 -0.1" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
