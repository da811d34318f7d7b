<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the cg-mrac graph's processes: a participant lease of 4 s (Fast DDS's
  default is 20 s). A node that dies without saying goodbye (SIGKILL, a crash) then vanishes from
  every other participant's view of the graph within 4 s instead of 20 s, so the checks for
  another graph on the domain (docs/faults.md) do not mistake a just-killed node for a live one,
  and a respawned node is not shown twice for long.
  Writers: a heartbeat every 50 ms (Fast DDS's default is 3 s). A reliable reader delivers in
  order, so one sample lost on the way (a loaded machine: the reader's shared-memory port
  overflowed) holds back every later sample of that writer until the next heartbeat brings the
  repair. With 3 s the plant could end its run before the repair came, and the recorder missed the
  last samples (demo under load: 121 of 400 in 1 of 4 runs); acknowledgements come once per
  heartbeat too, so the plant's end-of-run wait for them (wait_for_all_acked, 1 s per publisher)
  took 2.0-2.6 s; now 0.06 s (bench/loaded_demo.py).
  Readers: history memory DYNAMIC, each sample's buffer freed once taken. rmw_fastrtps's own
  choice (PREALLOCATED_WITH_REALLOC) grows a pooled buffer to the largest sample ever received
  and keeps it: one 20 MB message from a neighbour cost every node that took it 23 MiB of RSS for
  the rest of the run; with DYNAMIC 0.1 MiB (bench/hostile_inputs.py, docs/faults.md "hostile and
  odd inputs"). rmw_fastrtps reads the history memory policy and publish mode from XML only with
  RMW_FASTRTPS_USE_QOS_FROM_XML=1: every node sets it for itself when this profile is the one in
  use (cg_common.ros_node.graph_dds_defaults; the profile_name cg_mrac_graph_reader marks it),
  so this profile states what rmw_fastrtps would otherwise set: the writers' synchronous
  publishing (the Jazzy default; asynchronous costs 2x the CPU per round trip here),
  PREALLOCATED_WITH_REALLOC and no data sharing (rmw_fastrtps turns it off; left on, /clock
  would use it), and the discovery endpoints' PREALLOCATED_WITH_REALLOC (rmw_fastrtps: "allow
  reallocation to support discovery messages bigger than 5000 bytes"; Fast DDS's own default
  keeps 5000-byte buffers).
  Everything else stays at Fast DDS's defaults (shared memory + UDPv4 on the host).
  The supervisor and the launch file set FASTRTPS_DEFAULT_PROFILES_FILE (Fast DDS 2.x, ROS 2
  Jazzy) and FASTDDS_DEFAULT_PROFILES_FILE (Fast DDS 3.x) to this file for the nodes they start,
  unless one of them is set already (your own profile wins).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cg_mrac_graph" is_default_profile="true">
    <rtps>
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
  <data_writer profile_name="cg_mrac_graph_writer" is_default_profile="true">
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
