# pre-commit hook definition (https://pre-commit.com); usage in docs/ci.md.
- id: portcheck
  name: portcheck (controller safe on every VHC)
  description: Prove that the ACC controller keeps the safe set of every VHC it ships to (answers from target/portcheck/cache when nothing changed).
  entry: cargo-portcheck check -q
  language: rust
  pass_filenames: false
  files: '\.(c|h|toml|json)$'
