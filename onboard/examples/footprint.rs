//! A bare-metal image of the onboard node for measuring code and RAM size
//! (`.ci/run` prints it with `llvm-size`). On thumbv7em-none-eabihf it links
//! a `_start` that builds the node in a static and polls it with a fake
//! clock, so everything the node can run is linked; on a host it is empty.
//!
//! ```sh
//! cargo build -p onboard --release --no-default-features \
//!     --target thumbv7em-none-eabihf --example footprint
//! llvm-size -A target/thumbv7em-none-eabihf/release/examples/footprint
//! ```
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod image {
    use core::mem::MaybeUninit;
    use core::ptr::addr_of_mut;

    use onboard::node::{AutopilotOutput, NodeConfig, Output, QpPlanner};
    use onboard::qp::Settings;
    use onboard::{Instant, OnboardNode};
    use protocol::{Decoder, Message};

    // The node lives in .bss, as it would on a flight controller.
    static mut NODE: MaybeUninit<OnboardNode> = MaybeUninit::uninit();
    static mut DECODER: Decoder = Decoder::new();
    static mut SINK: u32 = 0;

    fn radio_bytes() -> &'static [u8] {
        // A real image would read its UART here.
        unsafe { core::slice::from_raw_parts(0x2000_0000 as *const u8, 64) }
    }

    #[no_mangle]
    pub extern "C" fn _start() -> ! {
        let Ok(planner) = QpPlanner::new(Settings::default()) else {
            loop {}
        };
        let Ok(node) = OnboardNode::new(NodeConfig::new(1), planner) else {
            loop {}
        };
        // SAFETY: single-threaded bare-metal entry; these statics are used
        // nowhere else.
        let (node, decoder, sink) = unsafe {
            (*addr_of_mut!(NODE)).write(node);
            (
                (*addr_of_mut!(NODE)).assume_init_mut(),
                &mut *addr_of_mut!(DECODER),
                &mut *addr_of_mut!(SINK),
            )
        };
        let mut t = 0u64;
        loop {
            t += 1000;
            let mut inbox: [Option<Message>; 4] = [None, None, None, None];
            for (slot, frame) in inbox.iter_mut().zip(decoder.feed(radio_bytes()).flatten()) {
                *slot = Some(frame.message);
            }
            node.poll(Instant::from_micros(t), inbox.iter().flatten(), &mut |o| {
                *sink = sink.wrapping_add(match o {
                    Output::Radio { message, .. } => message.id().id(),
                    Output::Autopilot(AutopilotOutput::Setpoint { ned, .. }) => {
                        ned.position[0].to_bits()
                    }
                    _ => 1,
                });
            });
        }
    }

    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo) -> ! {
        loop {}
    }
}
