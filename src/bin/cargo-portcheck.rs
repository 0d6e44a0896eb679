fn main() {
    eprintln!("cargo-portcheck: not yet wired");
    std::process::exit(2);
}
