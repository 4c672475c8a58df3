# The Fluxpin instance: UDP telemetry (live runs), a file link for tm.ccsds (lockstep
# runs, copied into @INCOMING@), UDP telecommands, and the XTCE database generated from
# fsw/core/src/ccsds/table.rs.
services:
  - class: org.yamcs.archive.XtceTmRecorder
  - class: org.yamcs.archive.ParameterRecorder
  - class: org.yamcs.archive.AlarmRecorder
  - class: org.yamcs.archive.EventRecorder
  - class: org.yamcs.archive.ReplayServer
  - class: org.yamcs.archive.CommandHistoryRecorder
  - class: org.yamcs.parameterarchive.ParameterArchive
    args:
      realtimeFiller:
        enabled: true
        flushInterval: 1
      backFiller:
        enabled: false
  - class: org.yamcs.ProcessorCreatorService
    args:
      name: realtime
      type: realtime

dataLinks:
  - name: tm_udp
    class: org.yamcs.tctm.UdpTmDataLink
    stream: tm_realtime
    port: @TM_PORT@
    # Room for bursts: every datagram the fsw sends is to be archived.
    maxLength: 2048
    packetPreprocessorClassName: org.yamcs.tctm.GenericPacketPreprocessor
    packetPreprocessorArgs: &pp
      # Generation time: the u64 Unix milliseconds right after the primary header.
      timestampOffset: 6
      timeEncoding:
        type: FIXED
        size: 8
        multiplier: 1
        epoch: UNIX
      # The packet sequence control and length words (with the time: the archive key).
      seqCountOffset: 2
      # CRC-16/CCITT-FALSE over every preceding byte, as the last two bytes (sic).
      errorDetection:
        type: CRC-16-CCIIT

  - name: tm_file
    class: org.yamcs.tctm.FilePollingTmDataLink
    stream: tm_dump
    incomingDir: @INCOMING@
    deleteAfterImport: true
    packetPreprocessorClassName: org.yamcs.tctm.GenericPacketPreprocessor
    packetPreprocessorArgs: *pp

  - name: tc_udp
    class: org.yamcs.tctm.UdpTcDataLink
    stream: tc_realtime
    host: 127.0.0.1
    port: @TC_PORT@
    # Fills the CCSDS length and per-APID sequence count, appends the CRC-16/CCITT-FALSE.
    commandPostprocessorClassName: org.yamcs.tctm.pus.PusCommandPostprocessor
    commandPostprocessorArgs:
      errorDetection:
        type: CRC-16-CCIIT

mdb:
  - type: xtce
    args:
      file: @MDB@

streamConfig:
  tm:
    - name: tm_realtime
      processor: realtime
    - name: tm_dump
  cmdHist: ["cmdhist_realtime", "cmdhist_dump"]
  event: ["events_realtime", "events_dump"]
  param: ["pp_realtime", "sys_param", "proc_param"]
  parameterAlarm: ["alarms_realtime"]
  eventAlarm: ["event_alarms_realtime"]
  tc:
    - name: tc_realtime
      processor: realtime
