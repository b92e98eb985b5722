# A sweep split over 4 runners, then merged. Copy to .github/workflows/sweep.yml and set
# SWEEP and SHARDS (the matrix's list must hold 0 .. SHARDS-1).
name: sweep
on: workflow_dispatch
env:
  SWEEP: hil-test/sweeps/host_link_noise_seeds.toml
  SHARDS: 4
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        shard: [0, 1, 2, 3]
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - run: >
          cargo run --release --features lynx-hil/arrow --
          sweep "$SWEEP" --shard "${{ matrix.shard }}/$SHARDS" --out "shard-${{ matrix.shard }}"
      - uses: actions/upload-artifact@v4
        with:
          name: shard-${{ matrix.shard }}
          path: shard-${{ matrix.shard }}
  merge:
    needs: shard
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: actions/download-artifact@v4
        with:
          pattern: shard-*
          path: shards
      - run: cargo run --release --features lynx-hil/arrow -- sweep merge sweep shards/shard-*
      - uses: actions/upload-artifact@v4
        with:
          name: sweep
          path: sweep
