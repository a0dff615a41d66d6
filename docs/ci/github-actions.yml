# .github/workflows/rig-ci.yml: CI against the emulated robot (rig's
# docs/ci.md). Builds rig, runs protocols/ci.toml on the emulated station,
# keeps the run directory and the JUnit file, and compares the run with the
# reference run committed under ci/reference/.
name: rig CI against the twin
on: [push, pull_request]

# The JUnit reporter writes a check run.
permissions:
  contents: read
  checks: write

jobs:
  twin:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - name: Build
        run: cargo build --release --locked
      - name: Run protocols/ci.toml (exit 1 when a limit fails)
        run: ./target/release/rig run protocols/ci.toml --out runs --junit junit.xml
      - name: Compare with the reference run (exit 1 when significantly worse)
        if: always()
        run: |
          run=$(ls -d runs/ci-* | head -1)
          ./target/release/rig compare ci/reference/ci-* "$run" --out compare --fail-if-worse
      - name: Keep the run, the comparison and the JUnit file
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: rig-ci
          path: |
            runs/
            compare/
            junit.xml
      - name: Show the JUnit results
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: junit.xml
