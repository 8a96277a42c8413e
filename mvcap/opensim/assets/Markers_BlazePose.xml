<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<!-- Mediapipe BlazePose markers for Model_Pose2Sim.osim.-->
	<MarkerSet name="markerset">
		<objects>
			<Marker name="Nose">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/head</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.116266 0.0126096 0.000152885</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LEye">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/head</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0781497 0.0467611 -0.0311069</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="REye">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/head</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0781497 0.0467611 0.0311069</location>
			</Marker>
			<Marker name="LShoulder">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/torso</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.012751615047454833 0.36630706509036348 -0.20157419735588852</location>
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
			<Marker name="LElbow">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/humerus_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.025000000000000001 -0.29795500000000003 0.0087376499999999996</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RElbow">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/humerus_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.025000000000000001 -0.29795500000000003 -0.0087376499999999996</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LWrist">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/radius_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00017358908136026123 -0.23509597713454577 -0.0097437949950177141</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RWrist">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/radius_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00017358908136026123 -0.23509597713454577 0.0097437949950177141</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LHip">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.063927444458007812 -0.081343112945556642 -0.10540640790244724</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RHip">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.063927444458007812 -0.081343112945556642 0.10540640790244724</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LKnee">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/femur_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00541048 -0.397886 -0.000611877</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RKnee">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/femur_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00541048 -0.397886 0.000611877</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LAnkle">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00028630976101194031 -0.408051 -0.014959548491229383</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RAnkle">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/tibia_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>-0.00028630976101194031 -0.408051 0.014959548491229383</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LBigToe">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/toes_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.036133715720415335 0.0098671249644912366 -0.0001010555758379196</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="LHeel">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/calcn_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.013586029137032551 0.023304361603446754 0.0018867170601417895</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RBigToe">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/toes_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.036133699999999998 0.0098671200000000001 0.000101056</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RHeel">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/calcn_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.013586029137032551 0.023304361603446754 -0.0018867170601417895</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
			<Marker name="RThumb">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0075348157779870639 -0.036548419754161642 0.029456564527217635</location>
			</Marker>
			<Marker name="RPinky">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0045451700000000003 -0.061300100000000003 -0.014990099999999999</location>
			</Marker>
			<Marker name="RIndex">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_r</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0015161 -0.062745899999999993 0.0179028</location>
			</Marker>
			<Marker name="LThumb">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0077428581630906296 -0.033047749078265909 -0.034977573532400157</location>
			</Marker>
			<Marker name="LPinky">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0015160982268146599 -0.062745890097287413 0.017902779733868782</location>
			</Marker>
			<Marker name="LIndex">
				<!--Path to a Component that satisfies the Socket 'parent_frame' of type PhysicalFrame (description: The frame to which this station is fixed.).-->
				<socket_parent_frame>/bodyset/hand_l</socket_parent_frame>
				<!--The fixed location of the station expressed in its parent frame.-->
				<location>0.0045451709069429429 -0.061300058969924867 -0.01499006442552921</location>
				<!--Flag (true or false) specifying whether the marker is fixed in its parent frame during the marker placement step of scaling.  If false, the marker is free to move within its parent Frame to match its experimental counterpart.-->
				<fixed>true</fixed>
			</Marker>
		</objects>
		<groups />
	</MarkerSet>
</OpenSimDocument>
