//! Test-only: loopback ports reserved so that no other test can take them.

/// A loopback port reserved until the returned lock file closes: the scheme of the
/// system tests' `ReservedPort` (tests/src/lib.rs), in the same directory and
/// range, so that the two never hand out the same port. A port the OS handed out
/// for port 0 and that was closed again is free for anyone (another test's
/// listener, any outgoing connection) until the gateway binds it; these ports come
/// from just below the kernel's ephemeral range, which the OS never hands out by
/// itself, and each is held under an exclusive lock that every test respects (the
/// kernel drops it when the process ends, however it ends).
pub(crate) fn reserve_port() -> (u16, std::fs::File) {
    const SPAN: u16 = 2000;
    let (low, high) = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|text| {
            let mut bounds = text.split_whitespace().map(|n| n.parse::<u16>().ok());
            Some((bounds.next()??, bounds.next()??))
        })
        .unwrap_or((32768, 60999));
    let range = if low >= 1024 + SPAN {
        low - SPAN..low
    } else {
        assert!(high <= u16::MAX - SPAN, "no ports to reserve");
        high + 1..high + 1 + SPAN
    };
    let locks = std::env::temp_dir().join("priornav-test-ports");
    std::fs::create_dir_all(&locks).unwrap();
    for port in range {
        let lock = std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(locks.join(format!("{port}.lock")))
            .unwrap();
        if lock.try_lock().is_ok()
            && std::net::TcpListener::bind(("127.0.0.1", port)).is_ok()
            && std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok()
        {
            return (port, lock);
        }
    }
    panic!("no loopback port left to reserve");
}
