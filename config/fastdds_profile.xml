<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile shipped with muscle_ros (Fast DDS 2.14 syntax, the version the
  ROS 2 Jazzy rmw_fastrtps_cpp carries; Fast DDS 3.x reads it too).

  muscle_node loads it by default (muscle_ros.ros.middleware.use_bundled_profile):
  it sets FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE to this
  file before the ROS context starts, unless one of them is already set (the
  user's profile wins) or MUSCLE_ROS_DDS_PROFILE=off. Other processes (RViz, a
  recorder) load it when started with
      FASTRTPS_DEFAULT_PROFILES_FILE=<share>/muscle_ros/config/fastdds_profile.xml

  Why: one marker set of the bundled arm scene is 2.95 MB (4.9 MB with strain
  colours), ten reliable Markers of about 290 KB, sent as 64 KB fragments. With
  the defaults the writer's shared-memory segment is 512 KB, so a set does not
  fit and fragments are lost; a reliable writer repairs them after its next
  heartbeat, 3 s by default: the 2-3 s stalls. Either setting alone removes the
  stalls (a large segment: nothing lost; a short heartbeat: repaired within about
  one period); both are set.

  Across hosts shared memory does not apply: data goes over UDPv4 (below). Raise
  net.core.rmem_max / wmem_max on both hosts; on a link slower than the marker
  traffic (about 3 MB per set times the marker rate) lower max_marker_rate or lod,
  or add a flow controller (participant rtps/flow_controller_descriptor_list, and
  publishMode ASYNCHRONOUS with its flow_controller_name, with
  RMW_FASTRTPS_PUBLICATION_MODE=AUTO so the rmw keeps the profile's mode).
  With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST the rmw adds its own default
  shared-memory and UDP transports after these two (a second, 512 KB segment).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <profiles>
        <transport_descriptors>
            <!-- Same host: shared memory. The segment (one per participant, in
                 /dev/shm, written to once at start) holds the samples a writer has
                 sent and a reader has not taken yet: 32 MB is about six full marker
                 sets with colours, ten without. -->
            <transport_descriptor>
                <transport_id>muscle_ros_shm</transport_id>
                <type>SHM</type>
                <segment_size>33554432</segment_size>
                <port_queue_capacity>1024</port_queue_capacity>
            </transport_descriptor>
            <!-- Discovery, and data to other hosts: UDP with 4 MB socket buffers
                 (a bit more than a marker set). Linux caps them at
                 net.core.wmem_max / net.core.rmem_max: raise those to 4194304 or
                 more on both hosts for the size to take effect. -->
            <transport_descriptor>
                <transport_id>muscle_ros_udp</transport_id>
                <type>UDPv4</type>
                <sendBufferSize>4194304</sendBufferSize>
                <receiveBufferSize>4194304</receiveBufferSize>
                <non_blocking_send>false</non_blocking_send>
            </transport_descriptor>
        </transport_descriptors>

        <participant profile_name="muscle_ros_participant" is_default_profile="true">
            <rtps>
                <userTransports>
                    <transport_id>muscle_ros_shm</transport_id>
                    <transport_id>muscle_ros_udp</transport_id>
                </userTransports>
                <useBuiltinTransports>false</useBuiltinTransports>
            </rtps>
        </participant>

        <!-- Every writer of the process (reliable ones use the times). -->
        <data_writer profile_name="muscle_ros_writer" is_default_profile="true">
            <qos>
                <!-- The rmw sets the publish mode itself (SYNCHRONOUS unless
                     RMW_FASTRTPS_PUBLICATION_MODE says otherwise); this applies
                     with RMW_FASTRTPS_PUBLICATION_MODE=AUTO. -->
                <publishMode>
                    <kind>SYNCHRONOUS</kind>
                </publishMode>
            </qos>
            <times>
                <!-- A lost fragment is repaired within one period, not 3 s. -->
                <heartbeatPeriod>
                    <sec>0</sec>
                    <nanosec>50000000</nanosec>
                </heartbeatPeriod>
                <!-- Resend as soon as a reader asks (default 5 ms). -->
                <nackResponseDelay>
                    <sec>0</sec>
                    <nanosec>0</nanosec>
                </nackResponseDelay>
                <nackSupressionDuration>
                    <sec>0</sec>
                    <nanosec>0</nanosec>
                </nackSupressionDuration>
            </times>
        </data_writer>

        <!-- Every reader of the process: answer a heartbeat at once (default 5 ms). -->
        <data_reader profile_name="muscle_ros_reader" is_default_profile="true">
            <times>
                <heartbeatResponseDelay>
                    <sec>0</sec>
                    <nanosec>0</nanosec>
                </heartbeatResponseDelay>
            </times>
        </data_reader>
    </profiles>
</dds>
