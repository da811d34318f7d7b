<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for the compose graph: UDPv4 only, no shared-memory transport.
  Containers on a bridge network have separate /dev/shm and IPC namespaces, so Fast DDS's
  default shared-memory transport cannot reach a peer in another container; with this profile
  every participant talks UDPv4 over the bridge. Loaded through FASTRTPS_DEFAULT_PROFILES_FILE
  (Fast DDS 2.x, ROS 2 Jazzy) / FASTDDS_DEFAULT_PROFILES_FILE (Fast DDS 3.x), see compose.yaml.
  The 4 s participant lease is the graph's own (ros2_ws/src/cg_bringup/config/fastdds_graph.xml,
  docs/faults.md): a node that dies without goodbye leaves the others' view within 4 s; so is the
  writers' 50 ms heartbeat (a lost sample is repaired within 50 ms, not Fast DDS's 3 s), and so are
  the writers' and readers' memory settings (the readers' DYNAMIC history: a neighbour's 20 MB
  message is freed once taken; the profile_name cg_mrac_graph_reader makes every node apply them,
  see the comment in fastdds_graph.xml).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cg_udpv4</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cg_udpv4_only" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cg_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>4</sec></leaseDuration>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
        <readerHistoryMemoryPolicy>PREALLOCATED_WITH_REALLOC</readerHistoryMemoryPolicy>
        <writerHistoryMemoryPolicy>PREALLOCATED_WITH_REALLOC</writerHistoryMemoryPolicy>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="cg_udpv4_writer" is_default_profile="true">
    <qos>
      <publishMode><kind>SYNCHRONOUS</kind></publishMode>
      <data_sharing><kind>OFF</kind></data_sharing>
    </qos>
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
    <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
  </data_writer>
  <data_reader profile_name="cg_mrac_graph_reader" is_default_profile="true">
    <qos>
      <data_sharing><kind>OFF</kind></data_sharing>
    </qos>
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_reader>
</profiles>
