//! The replay as a program: on thumbv7em-none-eabihf a Cortex-M4F image
//! (cortex-m-rt, F405 memory layout in `memory.x`, report over
//! semihosting), on the host a plain binary printing the same report to
//! stdout.
//!
//! The image also measures itself and prints it on `# ` lines: the stack
//! high-water mark (the CCM stack is painted before the node is built and
//! read back after the replay), SysTick cycles of the poll that solves
//! the QP, and cycles and instructions of the in-flight re-solves
//! (`resolve.rs`: the ADMM cold and warm). Under `qemu-system-arm -icount shift=0` one instruction is 1 ns
//! of virtual time and SysTick counts the core clock (168 MHz on this
//! machine), so cycles / 0.168 are instructions.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    use firmware::replay::run;
    use firmware::resolve::Resolve;
    use firmware::script::Script;
    use firmware::session::Session;

    struct Stdout(String);
    impl core::fmt::Write for Stdout {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            self.0.push_str(s);
            Ok(())
        }
    }
    let script = match Script::parse(firmware::PAPER_CORRIDOR) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("firmware: {e}");
            std::process::exit(1);
        }
    };
    let mut session = Box::new(Session::new(0));
    let mut resolve = Box::new(Resolve::new());
    let mut out = Stdout(String::new());
    run(&mut session, &mut resolve, &script, &mut out, None)
        .expect("a String never fails to write");
    print!("{}", out.0);
}

#[cfg(target_os = "none")]
mod image;
