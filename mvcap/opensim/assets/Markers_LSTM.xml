<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<!-- OpenCap LSTM markers for Model_Pose2Sim.osim.-->
	<MarkerSet name="markerset">
		<objects>
		<Marker name="r.ASIS_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.028000000000000001 0.01 0.128</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L.ASIS_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.028000000000000001 0.01 -0.128</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r.PSIS_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.154 0.025000000000000001 0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L.PSIS_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.154 0.025000000000000001 -0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_knee_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0080000000000000002 -0.40400000000000003 0.055</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_mknee_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.010999999999999999 -0.40100000000000002 -0.055</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_ankle_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.02 -0.38500000000000001 0.052999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_mankle_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0060000000000000001 -0.38 -0.037999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_toe_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.18684400000000001 0.0083665300000000005 0.0052662100000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_5meta_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.14000000000000001 0.0050000000000000001 0.065000000000000002</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_calc_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.032161500000000003 0.032569300000000002 -0.011169500000000001</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_knee_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0080000000000000002 -0.40400000000000003 -0.055</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_mknee_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.010999999999999999 -0.40100000000000002 0.055</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_ankle_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.02 -0.38500000000000001 -0.052999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_mankle_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0060000000000000001 -0.38 0.037999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_toe_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.18684400000000001 0.0083665300000000005 -0.00526621</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_calc_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.0321615 0.0325693 0.0111695</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_5meta_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/calcn_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.14000000000000001 0.0050000000000000001 -0.065000000000000002</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_shoulder_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/torso</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0 0.41799999999999998 0.14199999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_shoulder_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/torso</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0 0.41799999999999998 -0.14199999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="C7_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/torso</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.080000000000000002 0.41999999999999998 0.0030000000000000001</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_lelbow_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.014999999999999999 -0.28000000000000003 0.040000000000000001</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="r_melbow_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0022499999999999998 -0.28599999999999998 -0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="r_lwrist_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/radius_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.00050000000000000001 -0.22500000000000001 0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="r_mwrist_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/radius_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.021999999999999999 -0.22500000000000001 -0.021999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="L_lelbow_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.014999999999999999 -0.28000000000000003 -0.040000000000000001</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="L_melbow_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0022499999999999998 -0.28599999999999998 0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="L_lwrist_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/radius_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.00050000000000000001 -0.22500000000000001 -0.050000000000000003</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="L_mwrist_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/radius_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.021999999999999999 -0.22500000000000001 0.021999999999999999</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>			
		<Marker name="r_thigh1_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.09 -0.15 0.07</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_thigh2_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.055 -0.25 0.085</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_thigh3_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.02 -0.14 0.1</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_thigh1_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.09 -0.15 -0.07</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_thigh2_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.055 -0.25 -0.085</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_thigh3_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.02 -0.14 -0.1</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>			
		<Marker name="r_sh1_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0 -0.115 0.07</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_sh2_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.026 -0.23 0.08</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="r_sh3_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.05 -0.22 0.08</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>			
		<Marker name="L_sh1_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0 -0.115 -0.07</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_sh2_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.026 -0.23 -0.08</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="L_sh3_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.05 -0.22 -0.08</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="RHJC_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.056276 -0.078490000000000004 0.077259999999999995</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="LHJC_study">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.056276 -0.078490000000000004 -0.077259999999999995</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>
		</Marker>
		<Marker name="RThumb">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.015900600000000001 -0.053530099999999997 0.045219599999999999</location>
		</Marker>
		<Marker name="RIndex">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0031182900000000001 -0.082610900000000001 0.0160293</location>
		</Marker>
		<Marker name="RPinky">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.00311312 -0.073810299999999995 -0.0325446</location>
		</Marker>
		<Marker name="LThumb">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.015900595366914239 -0.053530050744837965 -0.045219604622807212</location>
		</Marker>
		<Marker name="LIndex">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0031182929587494357 -0.082610892492083754 -0.016029259621825068</location>
		</Marker>
		<Marker name="LPinky">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.0031131181410346542 -0.073810317144973658 0.032544599634169884</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>false</fixed>		
		</Marker>	
		<Marker name="Nose">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/head</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.116266 0.0126096 0.000152885</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="REye">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/head</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.084464 0.0452599 0.0311069</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="LEye">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/head</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.084464 0.0452599 -0.0311069</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="RShoulder">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/torso</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.012751615047454833 0.36630706509036348 0.20157419735588852</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="LShoulder">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/torso</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>-0.012751615047454833 0.36630706509036348 -0.20157419735588852</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="RElbow">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_r</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.025000000000000001 -0.29795454784749797 -0.0087376529932870692</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
		</Marker>
		<Marker name="LElbow">
			<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
			<socket_parent_frame>/bodyset/humerus_l</socket_parent_frame>
			<!--The fixed location of the station expressed in its parent frame.-->
			<location>0.025000000000000001 -0.29795454784749797 0.0087376529932870692</location>
			<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
			<fixed>true</fixed>
			</Marker>
		</objects>
		<groups />
	</MarkerSet>
</OpenSimDocument>
