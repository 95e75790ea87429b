<?xml version="1.0"?>
<!--
  coopsearch: the project's MAVLink dialect.

  It includes common.xml unchanged and adds the messages of the search-sensor
  service and of the mesh between the vehicles' onboard planners. Message ids
  59100-59109 are used: no dialect of the mavlink/mavlink repository allocates them (its all.xml allocates 52100 upwards to the next public
  dialect and 60000 upwards to storm32), so ground stations built on common.xml or
  all.xml treat these frames as unknown and forward or ignore them.
  No commands or enums of the common range are redefined.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="COOPSEARCH_DETECTION">
      <description>Outcome of one scan of one search cell.</description>
      <entry value="0" name="COOPSEARCH_DETECTION_NONE">
        <description>The sensor saw no target in the cell.</description>
      </entry>
      <entry value="1" name="COOPSEARCH_DETECTION_TARGET">
        <description>The sensor reported a target in the cell.</description>
      </entry>
    </enum>
    <enum name="COOPSEARCH_PLANNER_STATE">
      <description>What an onboard planner is doing.</description>
      <entry value="0" name="COOPSEARCH_PLANNER_STATE_SEARCHING">
        <description>Deciding its vehicle's moves.</description>
      </entry>
      <entry value="1" name="COOPSEARCH_PLANNER_STATE_FINISHED">
        <description>The search is over; the vehicle was sent home.</description>
      </entry>
      <entry value="2" name="COOPSEARCH_PLANNER_STATE_VEHICLE_LOST">
        <description>Its vehicle was shot down or stopped answering: it decides no more.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="59100" name="COOPSEARCH_SCAN">
      <description>One reading of the on-board search sensor over one cell of the search grid, sent by the payload component. Delivery is reliable: the sensor repeats a scan until a COOPSEARCH_SCAN_ACK with the same session and seq arrives; receivers drop repeats by (system, component, session, seq).</description>
      <field type="uint32_t" name="session">Random non-zero number chosen when the sensor starts; a new value means the sequence restarted.</field>
      <field type="uint32_t" name="seq">Scan sequence number, 0, 1, 2, ... within the session.</field>
      <field type="uint64_t" name="time_usec" units="us">Simulation time of the reading since the vehicle started.</field>
      <field type="uint32_t" name="step">World step the reading belongs to (lockstep runs), 0 if unused.</field>
      <field type="int32_t" name="cell_x">Cell column index in the search grid.</field>
      <field type="int32_t" name="cell_y">Cell row index in the search grid.</field>
      <field type="int32_t" name="lat" units="degE7">Vehicle latitude at the reading.</field>
      <field type="int32_t" name="lon" units="degE7">Vehicle longitude at the reading.</field>
      <field type="float" name="alt" units="m">Vehicle altitude above home at the reading.</field>
      <field type="float" name="value">Raw sensor value (model defined), NaN if none.</field>
      <field type="uint8_t" name="detection" enum="COOPSEARCH_DETECTION">Detection outcome.</field>
    </message>
    <message id="59101" name="COOPSEARCH_SCAN_ACK">
      <description>Acknowledges one COOPSEARCH_SCAN; sent by the receiver for every copy it gets (also for repeats), addressed to the sensor component.</description>
      <field type="uint8_t" name="target_system">System ID of the sensor.</field>
      <field type="uint8_t" name="target_component">Component ID of the sensor.</field>
      <field type="uint32_t" name="session">Session of the acknowledged scan.</field>
      <field type="uint32_t" name="seq">Sequence number of the acknowledged scan.</field>
    </message>
    <message id="59102" name="COOPSEARCH_SENSOR_STATUS">
      <description>State of the scan stream, sent by the payload component once per second and at the end of each world step (lockstep runs). A receiver that has every seq below next_seq of this session has every scan of the steps up to step.</description>
      <field type="uint32_t" name="session">Session of the scan stream (as in COOPSEARCH_SCAN).</field>
      <field type="uint32_t" name="next_seq">Number of scans reported so far in the session (the next seq to be used).</field>
      <field type="uint32_t" name="step">Last world step marked complete by the world, 0 if unused.</field>
      <field type="uint64_t" name="time_usec" units="us">Simulation time since the vehicle started.</field>
      <field type="uint16_t" name="unacked">Scans sent but not yet acknowledged (saturates at 65535).</field>
    </message>
    <message id="59103" name="COOPSEARCH_MESH_STATE">
      <description>An onboard planner's message of one search step to its peers over the mesh: its observation of the step, its committed next state, whether it was terminated. It leads a datagram; with relay, the COOPSEARCH_MESH_OBSERVATION and COOPSEARCH_MESH_RECORD frames that follow in the same datagram carry what the sender learned the step before (as many as the counts say, with the same seq). Sent by the planner's component (MAV_COMP_ID_ONBOARD_COMPUTER) with its vehicle's system id. Receivers drop repeats by (system, session, seq).</description>
      <field type="uint32_t" name="session">Random non-zero number chosen when the planner starts.</field>
      <field type="uint32_t" name="seq">Datagram sequence number of the sender, 0, 1, 2, ... within the session.</field>
      <field type="uint32_t" name="step">Search step of the observation.</field>
      <field type="int32_t" name="cell_x">Column of the cell the sender scanned at this step.</field>
      <field type="int32_t" name="cell_y">Row of the cell the sender scanned at this step.</field>
      <field type="uint8_t" name="detection" enum="COOPSEARCH_DETECTION">Its reading.</field>
      <field type="int32_t" name="next_x">Column of the sender's committed next cell.</field>
      <field type="int32_t" name="next_y">Row of the sender's committed next cell.</field>
      <field type="uint8_t" name="next_heading">Heading of the committed next state, 0..7 = N, NE, E, SE, S, SW, W, NW.</field>
      <field type="uint8_t" name="terminated">1: the sender's vehicle was shot down at this step (its last message) or is lost.</field>
      <field type="uint8_t" name="observations">Number of COOPSEARCH_MESH_OBSERVATION frames that follow in this datagram.</field>
      <field type="uint8_t" name="records">Number of COOPSEARCH_MESH_RECORD frames that follow in this datagram.</field>
    </message>
    <message id="59104" name="COOPSEARCH_MESH_OBSERVATION">
      <description>One observation relayed in a COOPSEARCH_MESH_STATE datagram.</description>
      <field type="uint32_t" name="seq">The seq of the COOPSEARCH_MESH_STATE it travels with.</field>
      <field type="uint8_t" name="observer">System id of the vehicle that made the observation.</field>
      <field type="uint32_t" name="step">Search step of the observation.</field>
      <field type="int32_t" name="cell_x">Column of the cell scanned.</field>
      <field type="int32_t" name="cell_y">Row of the cell scanned.</field>
      <field type="uint8_t" name="detection" enum="COOPSEARCH_DETECTION">The reading.</field>
    </message>
    <message id="59105" name="COOPSEARCH_MESH_RECORD">
      <description>One record of another vehicle relayed in a COOPSEARCH_MESH_STATE datagram: its committed next state as sent at a step.</description>
      <field type="uint32_t" name="seq">The seq of the COOPSEARCH_MESH_STATE it travels with.</field>
      <field type="uint8_t" name="about">System id of the vehicle the record is of.</field>
      <field type="uint32_t" name="sent_step">The step that vehicle sent it at.</field>
      <field type="int32_t" name="next_x">Column of its committed next cell.</field>
      <field type="int32_t" name="next_y">Row of its committed next cell.</field>
      <field type="uint8_t" name="next_heading">Heading of its committed next state, 0..7.</field>
      <field type="uint8_t" name="terminated">1: it said it was terminated.</field>
    </message>
    <message id="59106" name="COOPSEARCH_MESH_TICK">
      <description>From a simulated mesh that runs in lockstep with the world, to every planner: every mesh datagram due by the end of this step has been delivered. A real mesh sends none: planners then apply what has arrived when they decide.</description>
      <field type="uint32_t" name="step">The search step completed.</field>
    </message>
    <message id="59107" name="COOPSEARCH_PLANNER_STATUS">
      <description>An onboard planner's state, sent to the ground station watching after each step it applied, and once per second.</description>
      <field type="uint32_t" name="step">Last search step whose news the planner applied.</field>
      <field type="double" name="local_uncertainty">Residual uncertainty U (eq. 28 of the search model) of the planner's own certainty map after that step.</field>
      <field type="uint8_t" name="state" enum="COOPSEARCH_PLANNER_STATE">What the planner is doing.</field>
    </message>
  </messages>
</mavlink>
