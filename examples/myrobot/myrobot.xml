<!--
  The robot of docs/guides/robots.md, "Add your robot": a small quadruped of the
  crab's modules, made to be copied.  A torso of three cube blocks (edge 0.1 m) in a
  row along x; four legs of two blocks stick out of its end blocks, two towards north
  (+y) and two towards south (-y), so it walks, as the crab does, along its legs.
  Each leg has a hip and a knee, both hinges about x: the leg swings up and down in
  the walking plane.  11 blocks, 5.5 kg.

  Every physical constant is the crab's module (gaitjax/assets/crab_quadruped.xml's
  header gives each source, figure by figure):
    position forcerange="-6 6"   Dynamixel MX-64 e-Manual: stall torque 6.0 N m at 12 V.
    position kp="29.3"           MX-64 (2.0) default Position P Gain 850 at the PWM
                                 limit 885 (e-Manual); Rhoban's BAM agrees.
    joint damping="0.909"        stall torque / no-load speed, 6.0 / 6.60 N m s/rad
                                 (e-Manual: 63 rpm at 12 V).
    joint armature="0.012"       rotor inertia through the 200:1 gears, and
    joint frictionloss="0.09"    gear friction: Rhoban's BAM identification of the
                                 MX-64 (armature 0.01195, friction_base 0.0904).
    geom mass="0.5"              a block's bill of materials (the crab's header).
    friction="0.5 ..."           ABS-like plastic on a hard floor (Engineering
                                 ToolBox's table: 0.3-0.6).

  It starts lying flat on the floor, all joints at zero, the tracked site at the
  origin.  Control at 125 Hz, timestep 0.004 s, 2 physics steps per control step.
-->
<mujoco model="myrobot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.004" integrator="implicitfast" iterations="20" ls_iterations="20">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <default class="block">
      <geom type="box" size="0.05 0.05 0.05" mass="0.5" contype="1" conaffinity="0"
            friction="0.5 0.005 0.0001" rgba="0.85 0.55 0.15 1"/>
    </default>
    <default class="servo">
      <joint type="hinge" range="-1.5707963 1.5707963" damping="0.909" armature="0.012"
             frictionloss="0.09"/>
      <position kp="29.3" kv="0" ctrlrange="-1.5707963 1.5707963" forcerange="-6 6"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1"
          friction="0.5 0.005 0.0001" rgba="0.4 0.45 0.5 1"/>

    <body name="torso" pos="0 0 0.05">
      <freejoint name="root"/>
      <geom name="torso" class="block" size="0.15 0.05 0.05" mass="1.5" rgba="0.2 0.4 0.8 1"/>
      <site name="center" pos="0 0 0" size="0.01"/>

      <body name="fl_thigh" pos="-0.1 0.1 0">
        <joint name="fl_hip" class="servo" axis="-1 0 0"/>
        <geom name="fl_thigh" class="block"/>
        <body name="fl_shin" pos="0 0.1 0">
          <joint name="fl_knee" class="servo" axis="-1 0 0"/>
          <geom name="fl_shin" class="block" rgba="0.7 0.4 0.1 1"/>
        </body>
      </body>
      <body name="fr_thigh" pos="0.1 0.1 0">
        <joint name="fr_hip" class="servo" axis="-1 0 0"/>
        <geom name="fr_thigh" class="block"/>
        <body name="fr_shin" pos="0 0.1 0">
          <joint name="fr_knee" class="servo" axis="-1 0 0"/>
          <geom name="fr_shin" class="block" rgba="0.7 0.4 0.1 1"/>
        </body>
      </body>
      <!-- the south legs are the north legs turned half a turn: the same joint angle
           lifts every leg, and the direction bit mirrors their motion -->
      <body name="bl_thigh" pos="-0.1 -0.1 0" euler="0 0 3.14159265">
        <joint name="bl_hip" class="servo" axis="-1 0 0"/>
        <geom name="bl_thigh" class="block"/>
        <body name="bl_shin" pos="0 0.1 0">
          <joint name="bl_knee" class="servo" axis="-1 0 0"/>
          <geom name="bl_shin" class="block" rgba="0.7 0.4 0.1 1"/>
        </body>
      </body>
      <body name="br_thigh" pos="0.1 -0.1 0" euler="0 0 3.14159265">
        <joint name="br_hip" class="servo" axis="-1 0 0"/>
        <geom name="br_thigh" class="block"/>
        <body name="br_shin" pos="0 0.1 0">
          <joint name="br_knee" class="servo" axis="-1 0 0"/>
          <geom name="br_shin" class="block" rgba="0.7 0.4 0.1 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="fl_hip_servo" joint="fl_hip" class="servo"/>
    <position name="fl_knee_servo" joint="fl_knee" class="servo"/>
    <position name="fr_hip_servo" joint="fr_hip" class="servo"/>
    <position name="fr_knee_servo" joint="fr_knee" class="servo"/>
    <position name="bl_hip_servo" joint="bl_hip" class="servo"/>
    <position name="bl_knee_servo" joint="bl_knee" class="servo"/>
    <position name="br_hip_servo" joint="br_hip" class="servo"/>
    <position name="br_knee_servo" joint="br_knee" class="servo"/>
  </actuator>

  <sensor>
    <framepos name="center_pos" objtype="site" objname="center"/>
    <framelinvel name="center_vel" objtype="site" objname="center"/>
    <clock name="clock"/>
  </sensor>
</mujoco>
