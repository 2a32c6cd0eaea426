<!-- Motorised split-crank FES tricycle with a seated rider: the rig of paper 003 (Cousin, Rouse, Dixon
     2021). Only the model; scene.xml adds floor, light and cameras. Every value and its source:
     README.md in this folder.
     Frame: x forward, y to the rider's left, z up. Crank axis (bottom bracket) at x = 0, z = 0.40 m.
     Crank angles (crank_left, crank_right): 0 with the crank pointing up, positive forward pedalling
     (hinge axis +y: the top pedal moves forward); in use the cranks are pi apart (q_R = q_L + pi).
     Rider joints: hip_* and knee_* are 0 at 90 deg of flexion and positive towards extension
     (hip flexion = 90 deg - q_hip, knee flexion = 90 deg - q_knee). Ankles are held at 90 deg (as by
     ankle-foot orthoses): each foot is rigid with its shank. The foot is joined to its pedal by a
     connect equality, so each leg is a closed chain hip - knee - pedal - crank with one degree of
     freedom (its crank angle). The 'home' keyframe is that chain solved for its constraints
     (python -m fesmj.scenarios.tricycle.keyframe writes it). The six muscles are driven by fesmj's muscle pipeline,
     which rewrites their dynamics at compile time; the values here are a nominal muscle for viewing. -->
<mujoco model="split_crank_tricycle">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <option timestep="0.001">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="visual">
      <geom group="2" contype="0" conaffinity="0" mass="0"/>
    </default>
    <default class="frame">
      <geom group="2" contype="0" conaffinity="0" mass="0" rgba="0.15 0.35 0.6 1"/>
    </default>
    <default class="skin">
      <geom group="2" contype="0" conaffinity="0" mass="0" rgba="0.85 0.66 0.55 1"/>
    </default>
    <default class="orthosis">
      <geom group="2" contype="0" conaffinity="0" mass="0" rgba="0.2 0.2 0.22 1"/>
    </default>
    <default class="wrap">
      <geom group="3" contype="0" conaffinity="0" mass="0" rgba="0.9 0.9 0.85 0.3"/>
    </default>
    <default class="muscle">
      <general dyntype="filterexact" dynprm="0.16" gaintype="fixed" gainprm="-1000" biastype="none"
               ctrllimited="true" ctrlrange="0 1"/>
      <site size="0.006" rgba="0.8 0.2 0.2 1" group="3"/>
    </default>
    <default class="crank">
      <!-- bearing, chain and motor friction (Coulomb and viscous) and the reflected motor, chainring and
           crank inertia, per side (README) -->
      <joint type="hinge" axis="0 1 0" armature="0.02" frictionloss="2.0" damping="0.4"/>
    </default>
    <default class="hip">
      <joint type="hinge" axis="0 1 0" range="-0.87 1.75" solreflimit="0.01 1"/>
    </default>
    <default class="knee">
      <joint type="hinge" axis="0 -1 0" range="-1.05 1.66" solreflimit="0.01 1"/>
    </default>
    <default class="pedal">
      <equality solref="0.002 1" solimp="0.99 0.999 0.001"/>
    </default>
    <default class="sensor_site">
      <site size="0.01" rgba="0.1 0.8 0.1 1" group="3"/>
    </default>
  </default>

  <asset>
    <material name="seat_pad" rgba="0.12 0.12 0.14 1"/>
    <material name="steel" rgba="0.62 0.64 0.67 1" specular="0.6" shininess="0.6"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="motor" rgba="0.3 0.3 0.32 1"/>
    <material name="shirt" rgba="0.3 0.45 0.3 1"/>
    <material name="trousers" rgba="0.25 0.28 0.4 1"/>
  </asset>

  <worldbody>
    <!-- Tricycle frame (static: a stationary trainer holds the tricycle): boom, seat, wheels, motors. -->
    <body name="frame" pos="0 0 0">
      <geom name="boom" class="frame" type="capsule" size="0.025" fromto="-0.75 0 0.30 0 0 0.40"/>
      <geom name="main_tube" class="frame" type="capsule" size="0.03" fromto="-1.30 0 0.28 -0.75 0 0.30"/>
      <geom name="cross_tube" class="frame" type="capsule" size="0.022" fromto="-0.55 -0.40 0.25 -0.55 0.40 0.25"/>
      <geom name="bottom_bracket" class="visual" material="steel" type="cylinder" size="0.025 0.07" pos="0 0 0.40" zaxis="0 1 0"/>
      <geom name="seat_pan" class="visual" material="seat_pad" type="box" size="0.20 0.20 0.03" pos="-0.86 0 0.345" euler="0 0.12 0"/>
      <geom name="backrest" class="visual" material="seat_pad" type="box" size="0.03 0.20 0.30" pos="-1.10 0 0.62" euler="0 -0.698 0"/>
      <geom name="front_wheel_left" class="visual" material="tyre" type="cylinder" size="0.25 0.02" pos="-0.55 0.42 0.25" zaxis="0 1 0"/>
      <geom name="front_wheel_right" class="visual" material="tyre" type="cylinder" size="0.25 0.02" pos="-0.55 -0.42 0.25" zaxis="0 1 0"/>
      <geom name="rear_wheel" class="visual" material="tyre" type="cylinder" size="0.25 0.02" pos="-1.45 0 0.25" zaxis="0 1 0"/>
      <!-- the two crank motors, mounted mirror-image on either side of the boom -->
      <geom name="motor_housing_left" class="visual" material="motor" type="cylinder" size="0.045 0.05" pos="-0.16 0.06 0.35" zaxis="0 1 0"/>
      <geom name="motor_housing_right" class="visual" material="motor" type="cylinder" size="0.045 0.05" pos="-0.16 -0.06 0.35" zaxis="0 1 0"/>
    </body>

    <!-- The rider: pelvis fixed to the seat (no joint), trunk reclined 40 deg on the backrest. Pelvis
         frame: x perpendicular to the trunk (forward), z along the trunk (up); hip joint centres at
         (-0.79, +-0.10, 0.45). -->
    <body name="pelvis" pos="-0.79 0 0.45" euler="0 -0.698 0">
      <geom name="pelvis_skin" class="visual" material="trousers" type="box" size="0.09 0.17 0.08" pos="-0.04 0 -0.01"/>
      <geom name="trunk" class="visual" material="shirt" type="capsule" size="0.13" fromto="-0.06 0 0.12 -0.06 0 0.42"/>
      <geom name="head" class="skin" type="sphere" size="0.10" pos="-0.06 0 0.68"/>
      <geom name="upper_arm_left" class="visual" material="shirt" type="capsule" size="0.04" fromto="-0.06 0.21 0.48 -0.02 0.24 0.20"/>
      <geom name="forearm_left" class="skin" type="capsule" size="0.032" fromto="-0.02 0.24 0.20 0.18 0.27 0.14"/>
      <geom name="upper_arm_right" class="visual" material="shirt" type="capsule" size="0.04" fromto="-0.06 -0.21 0.48 -0.02 -0.24 0.20"/>
      <geom name="forearm_right" class="skin" type="capsule" size="0.032" fromto="-0.02 -0.24 0.20 0.18 -0.27 0.14"/>
      <site name="hamstrings_left_origin" class="muscle" pos="-0.03 0.10 -0.065"/>
      <site name="gluteals_left_origin" class="muscle" pos="-0.07 0.10 0.03"/>
      <geom name="gluteal_left_wrap" class="wrap" type="cylinder" size="0.055 0.04" pos="0 0.10 0" zaxis="0 1 0"/>
      <site name="gluteal_left_side" class="muscle" pos="-0.07 0.10 -0.07"/>
      <site name="hamstrings_right_origin" class="muscle" pos="-0.03 -0.10 -0.065"/>
      <site name="gluteals_right_origin" class="muscle" pos="-0.07 -0.10 0.03"/>
      <geom name="gluteal_right_wrap" class="wrap" type="cylinder" size="0.055 0.04" pos="0 -0.10 0" zaxis="0 1 0"/>
      <site name="gluteal_right_side" class="muscle" pos="-0.07 -0.10 -0.07"/>

      <!-- Left leg (Winter 2009 Table 4.1, M = 75 kg, H = 1.78 m). Thigh frame: x from the hip to the knee,
           z anterior; drawn at q_hip = 0 (90 deg hip flexion). -->
      <body name="thigh_left" pos="0 0.10 0">
        <joint name="hip_left" class="hip"/>
        <inertial pos="0.1888 0 0" mass="7.5" diaginertia="0.0149 0.1492 0.1492"/>
        <geom name="thigh_left_skin" class="visual" material="trousers" type="capsule" size="0.06" fromto="0.02 0 0 0.42 0 0"/>
        <site name="quadriceps_left_origin" class="muscle" pos="0.0861 0 0.033"/>
        <geom name="patella_left_wrap" class="wrap" type="cylinder" size="0.015 0.03" pos="0.4601 0 0.025" zaxis="0 1 0"/>
        <site name="patella_left_side" class="muscle" pos="0.4961 0 0.06"/>
        <site name="gluteals_left_insertion" class="muscle" pos="0.10 0 -0.025"/>
        <geom name="hamstrings_left_wrap" class="wrap" type="cylinder" size="0.022 0.03" pos="0.4361 0 0" zaxis="0 1 0"/>
        <site name="hamstrings_left_side" class="muscle" pos="0.40 0 -0.06"/>
        <!-- Shank frame: drawn at q_knee = 0 (90 deg knee flexion): z from the ankle to the knee, x anterior. -->
        <body name="shank_left" pos="0.4361 0 0">
          <joint name="knee_left" class="knee"/>
          <inertial pos="0 0 -0.1896" mass="3.4875" diaginertia="0.0611 0.0611 0.0061"/>
          <geom name="shank_left_skin" class="skin" type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.42"/>
          <site name="quadriceps_left_insertion" class="muscle" pos="0.043 0 -0.0485"/>
          <site name="hamstrings_left_insertion" class="muscle" pos="-0.03 0 -0.045"/>
          <!-- Foot in its orthotic boot, rigid with the shank (ankle held at 90 deg): frame at the ankle. -->
          <body name="foot_left" pos="0 0 -0.4379">
            <inertial pos="0.0725 0 -0.035" mass="1.5875" diaginertia="0.0016 0.0079 0.0079"/>
            <geom name="foot_left_boot" class="orthosis" type="box" size="0.125 0.05 0.04" pos="0.075 0 -0.04"/>
            <geom name="afo_left" class="orthosis" type="box" size="0.015 0.05 0.10" pos="-0.05 0 0.06"/>
            <geom name="pedal_left_platform" class="visual" material="steel" type="box" size="0.06 0.055 0.008" pos="0.145 0 -0.093"/>
            <site name="foot_pedal_left" class="sensor_site" pos="0.145 0 -0.085"/>
          </body>
        </body>
      </body>

      <!-- Right leg: the mirror image of the left. -->
      <body name="thigh_right" pos="0 -0.10 0">
        <joint name="hip_right" class="hip"/>
        <inertial pos="0.1888 0 0" mass="7.5" diaginertia="0.0149 0.1492 0.1492"/>
        <geom name="thigh_right_skin" class="visual" material="trousers" type="capsule" size="0.06" fromto="0.02 0 0 0.42 0 0"/>
        <site name="quadriceps_right_origin" class="muscle" pos="0.0861 0 0.033"/>
        <geom name="patella_right_wrap" class="wrap" type="cylinder" size="0.015 0.03" pos="0.4601 0 0.025" zaxis="0 1 0"/>
        <site name="patella_right_side" class="muscle" pos="0.4961 0 0.06"/>
        <site name="gluteals_right_insertion" class="muscle" pos="0.10 0 -0.025"/>
        <geom name="hamstrings_right_wrap" class="wrap" type="cylinder" size="0.022 0.03" pos="0.4361 0 0" zaxis="0 1 0"/>
        <site name="hamstrings_right_side" class="muscle" pos="0.40 0 -0.06"/>
        <body name="shank_right" pos="0.4361 0 0">
          <joint name="knee_right" class="knee"/>
          <inertial pos="0 0 -0.1896" mass="3.4875" diaginertia="0.0611 0.0611 0.0061"/>
          <geom name="shank_right_skin" class="skin" type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.42"/>
          <site name="quadriceps_right_insertion" class="muscle" pos="0.043 0 -0.0485"/>
          <site name="hamstrings_right_insertion" class="muscle" pos="-0.03 0 -0.045"/>
          <body name="foot_right" pos="0 0 -0.4379">
            <inertial pos="0.0725 0 -0.035" mass="1.5875" diaginertia="0.0016 0.0079 0.0079"/>
            <geom name="foot_right_boot" class="orthosis" type="box" size="0.125 0.05 0.04" pos="0.075 0 -0.04"/>
            <geom name="afo_right" class="orthosis" type="box" size="0.015 0.05 0.10" pos="-0.05 0 0.06"/>
            <geom name="pedal_right_platform" class="visual" material="steel" type="box" size="0.06 0.055 0.008" pos="0.145 0 -0.093"/>
            <site name="foot_pedal_right" class="sensor_site" pos="0.145 0 -0.085"/>
          </body>
        </body>
      </body>
    </body>

    <!-- Cranks: decoupled, one hinge each, drawn pointing up (q = 0). The pedal body (massless, welded
         to its crank at the spindle) carries the power meter: a torque sensor at the crank axis, z along
         -y, so that its z component is the rider's torque on the crank, positive forward. -->
    <body name="crank_arm_left" pos="0 0.085 0.40">
      <joint name="crank_left" class="crank"/>
      <geom name="crank_arm_left" type="capsule" material="steel" size="0.012" fromto="0 0 0 0 0 0.17" mass="0.4" group="2" contype="0" conaffinity="0"/>
      <geom name="chainring_left" class="visual" material="steel" type="cylinder" size="0.09 0.003" pos="0 -0.012 0" zaxis="0 1 0"/>
      <body name="pedal_left" pos="0 0.015 0.17">
        <geom name="pedal_left_spindle" class="visual" material="steel" type="cylinder" size="0.007 0.02" pos="0 0 0" zaxis="0 1 0"/>
        <site name="pedal_left_spindle" class="sensor_site" pos="0 0 0"/>
        <site name="power_meter_left" class="sensor_site" pos="0 0 -0.17" zaxis="0 -1 0"/>
      </body>
    </body>
    <body name="crank_arm_right" pos="0 -0.085 0.40">
      <joint name="crank_right" class="crank"/>
      <geom name="crank_arm_right" type="capsule" material="steel" size="0.012" fromto="0 0 0 0 0 0.17" mass="0.4" group="2" contype="0" conaffinity="0"/>
      <geom name="chainring_right" class="visual" material="steel" type="cylinder" size="0.09 0.003" pos="0 0.012 0" zaxis="0 1 0"/>
      <body name="pedal_right" pos="0 -0.015 0.17">
        <geom name="pedal_right_spindle" class="visual" material="steel" type="cylinder" size="0.007 0.02" pos="0 0 0" zaxis="0 1 0"/>
        <site name="pedal_right_spindle" class="sensor_site" pos="0 0 0"/>
        <site name="power_meter_right" class="sensor_site" pos="0 0 -0.17" zaxis="0 -1 0"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="pedal_left" class="pedal" site1="foot_pedal_left" site2="pedal_left_spindle"/>
    <connect name="pedal_right" class="pedal" site1="foot_pedal_right" site2="pedal_right_spindle"/>
  </equality>

  <tendon>
    <spatial name="quadriceps_left_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="quadriceps_left_origin"/>
      <geom geom="patella_left_wrap" sidesite="patella_left_side"/>
      <site site="quadriceps_left_insertion"/>
    </spatial>
    <spatial name="hamstrings_left_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="hamstrings_left_origin"/>
      <geom geom="hamstrings_left_wrap" sidesite="hamstrings_left_side"/>
      <site site="hamstrings_left_insertion"/>
    </spatial>
    <spatial name="gluteals_left_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="gluteals_left_origin"/>
      <geom geom="gluteal_left_wrap" sidesite="gluteal_left_side"/>
      <site site="gluteals_left_insertion"/>
    </spatial>
    <spatial name="quadriceps_right_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="quadriceps_right_origin"/>
      <geom geom="patella_right_wrap" sidesite="patella_right_side"/>
      <site site="quadriceps_right_insertion"/>
    </spatial>
    <spatial name="hamstrings_right_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="hamstrings_right_origin"/>
      <geom geom="hamstrings_right_wrap" sidesite="hamstrings_right_side"/>
      <site site="hamstrings_right_insertion"/>
    </spatial>
    <spatial name="gluteals_right_tendon" width="0.008" rgba="0.75 0.15 0.15 1">
      <site site="gluteals_right_origin"/>
      <geom geom="gluteal_right_wrap" sidesite="gluteal_right_side"/>
      <site site="gluteals_right_insertion"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="quadriceps_left" class="muscle" tendon="quadriceps_left_tendon"/>
    <general name="hamstrings_left" class="muscle" tendon="hamstrings_left_tendon"/>
    <general name="gluteals_left" class="muscle" tendon="gluteals_left_tendon"/>
    <general name="quadriceps_right" class="muscle" tendon="quadriceps_right_tendon"/>
    <general name="hamstrings_right" class="muscle" tendon="hamstrings_right_tendon"/>
    <general name="gluteals_right" class="muscle" tendon="gluteals_right_tendon"/>
    <!-- crank motors: current (A) in, torque = gear x current at the crank; gear = B_e, negative on the
         left (mirror-image mounting); ctrlrange = the driver's current limit -->
    <motor name="motor_left" joint="crank_left" gear="-2.0" ctrllimited="true" ctrlrange="-12.5 12.5"/>
    <motor name="motor_right" joint="crank_right" gear="2.0" ctrllimited="true" ctrlrange="-12.5 12.5"/>
    <!-- the rider's own (volitional or involuntary, not stimulated) net joint torques, N m -->
    <motor name="rider_hip_left" joint="hip_left" gear="1" ctrllimited="true" ctrlrange="-30 30"/>
    <motor name="rider_knee_left" joint="knee_left" gear="1" ctrllimited="true" ctrlrange="-30 30"/>
    <motor name="rider_hip_right" joint="hip_right" gear="1" ctrllimited="true" ctrlrange="-30 30"/>
    <motor name="rider_knee_right" joint="knee_right" gear="1" ctrllimited="true" ctrlrange="-30 30"/>
  </actuator>

  <sensor>
    <jointpos name="crank_left_angle" joint="crank_left"/>
    <jointvel name="crank_left_velocity" joint="crank_left"/>
    <torque name="power_meter_left" site="power_meter_left"/>
    <jointpos name="crank_right_angle" joint="crank_right"/>
    <jointvel name="crank_right_velocity" joint="crank_right"/>
    <torque name="power_meter_right" site="power_meter_right"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="-0.150106761 0.060620991 0.316899484 0.137682660 0.000000000 3.141592654"/>
  </keyframe>
</mujoco>
