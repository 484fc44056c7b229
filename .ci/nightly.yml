# Example nightly workflow (GitHub Actions syntax): the whole scenario suite in 4 shards on a
# schedule, then one merged report. Each shard runs on its own machine; the data root holds the
# shared clips (videos/, mocap/) at the sha256 the scenarios name.
name: nightly-physics-regression
on:
  schedule:
    - cron: "0 2 * * *"
  workflow_dispatch: {}
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v4
      - run: bash scripts/setup
      - run: ./target/release/mimic regress --shard ${{ matrix.shard }}/4 --baseline reports/baselines/all.json --data-root "$MIMIC_DATA" --out reports/out/shard-${{ matrix.shard }} --jobs 2
        env:
          MIMIC_DATA: /data/mimic-shared
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: shard-${{ matrix.shard }}
          path: reports/out/shard-${{ matrix.shard }}
  merge:
    needs: shard
    if: always()
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
        with:
          path: shards
      - run: bash scripts/setup
      - run: ./target/release/mimic regress --merge shards/shard-1 shards/shard-2 shards/shard-3 shards/shard-4 --baseline reports/baselines/all.json --out reports/out/nightly
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: nightly-report
          path: reports/out/nightly   # regress.md, regress.json, junit.xml
