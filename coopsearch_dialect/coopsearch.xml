<?xml version="1.0"?>
<!--
  coopsearch: the project's MAVLink dialect.

  It includes common.xml unchanged and adds the messages of the search-sensor
  service. Message ids 59100-59109 are used: no dialect of the mavlink/mavlink
  repository allocates them (its all.xml allocates 52100 upwards to the next public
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
  </messages>
</mavlink>
