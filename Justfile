# gearsim tasks. `just` is optional: each recipe is a plain cargo command.

# The main job on the built-in default, the paper's gearbox (the README's first command;
# `--resume` makes a second run finish what the first left, or report it done).
run:
    cargo run --release -p gearsim -- sweep sweeps/paper-defects.toml --out results/paper-defects --resume

# One case of the paper's gearbox, its summary printed.
simulate:
    cargo run --release -p gearsim -- simulate

# The test suite (what CI runs, without its fmt/clippy/pip steps).
test:
    cargo test --workspace --release

# Formatting and lints, as CI checks them.
lint:
    cargo fmt --all -- --check
    cargo clippy --workspace --all-targets --release -- -D warnings
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

# Benchmarks (solver, sweep, features).
bench:
    cargo bench -p gearsim-benches

# Everything CI does.
ci:
    bash .ci/run

# Regenerate docs/paper-reproduction.md and its figures from `gearsim reproduce paper`.
reproduce-docs:
    cargo run --release -p gearsim -- reproduce paper --out target/paper-reproduction
    mkdir -p docs/paper-reproduction
    cp target/paper-reproduction/plots/*.png docs/paper-reproduction/
    sed 's#(plots/#(paper-reproduction/#' target/paper-reproduction/report.md > docs/paper-reproduction.md
