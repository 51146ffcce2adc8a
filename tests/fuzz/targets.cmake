# The libFuzzer targets: tests/fuzz/<name>_fuzzer.cc, seeds in corpus/<name>/,
# kept crash inputs in regressions/<name>/ (scripts/fuzz.sh runs them all).
set(EVORTHO_FUZZ_TARGETS
  evt3 evt2 dat events_h5 mcap ros2_messages
  events_h5_layout csv gnss gcp frames_folder kalibr exif jpeg)
