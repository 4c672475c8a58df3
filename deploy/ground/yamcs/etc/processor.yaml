# Processor types of the Fluxpin instance.
realtime:
  services:
    - class: org.yamcs.StreamTmPacketProvider
    - class: org.yamcs.StreamTcCommandReleaser
    - class: org.yamcs.tctm.StreamParameterProvider
    - class: org.yamcs.algorithms.AlgorithmManager
    - class: org.yamcs.parameter.LocalParameterManager
  config:
    subscribeAll: true
    alarm:
      parameterCheck: true
    tmProcessor:
      ignoreOutOfContainerEntries: false

Archive:
  services:
    - class: org.yamcs.tctm.ReplayService
  config:
    subscribeAll: true

ArchiveRetrieval:
  services:
    - class: org.yamcs.tctm.ReplayService
  config:
    subscribeAll: true

ParameterArchive:
  services:
    - class: org.yamcs.tctm.ReplayService
  config:
    subscribeAll: true
