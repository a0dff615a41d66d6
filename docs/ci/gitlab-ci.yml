# .gitlab-ci.yml: CI against the emulated robot (rig's docs/ci.md). Builds
# rig, runs protocols/ci.toml on the emulated station, keeps the run
# directory, the comparison with the committed reference run and the JUnit
# file, which GitLab shows in the merge request.
rig-twin:
  image: rust:1.95
  timeout: 30m
  script:
    - cargo build --release --locked
    # Exit 1 when a limit fails; the comparison still runs (after_script
    # would lose the exit code, so the status is kept and returned).
    - status=0
    - ./target/release/rig run protocols/ci.toml --out runs --junit junit.xml || status=$?
    - ./target/release/rig compare ci/reference/ci-* runs/ci-* --out compare --fail-if-worse || status=$?
    - exit $status
  artifacts:
    when: always
    paths:
      - runs/
      - compare/
      - junit.xml
    reports:
      junit: junit.xml
