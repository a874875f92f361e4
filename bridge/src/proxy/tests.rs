use super::*;

/// An echo server on a free port.
fn echo() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut s) = stream else { return };
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = s.read(&mut buf) {
                    if n == 0 || s.write_all(&buf[..n]).is_err() {
                        return;
                    }
                }
            });
        }
    });
    addr
}

fn local() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

#[test]
fn shapes_parse_with_units_and_bad_ones_name_the_part() {
    let s: LinkShape = "delay=2ms,jitter=1000us,loss=0.01".parse().unwrap();
    assert_eq!(s.delay, Duration::from_millis(2));
    assert_eq!(s.jitter, Duration::from_millis(1));
    assert_eq!(s.loss, 0.01);
    assert_eq!("".parse::<LinkShape>().unwrap(), LinkShape::default());
    for (bad, names) in [
        ("delay=2parsecs", "delay"),
        ("loss=1.5", "loss"),
        ("speed=3", "speed"),
        ("delay=1ms,jitter=2ms", "jitter"),
        ("delay", "key=value"),
    ] {
        let e = bad.parse::<LinkShape>().unwrap_err();
        assert!(e.contains(names), "{bad}: {e}");
    }
}

#[test]
fn every_byte_arrives_in_order_no_earlier_than_the_delay_even_when_chunks_are_lost() {
    let shape = LinkShape {
        delay: Duration::from_millis(3),
        jitter: Duration::from_millis(1),
        loss: 0.2,
    };
    let proxy = Proxy::start(local(), echo(), shape, 7).unwrap();
    let mut s = TcpStream::connect(proxy.addr()).unwrap();
    s.set_nodelay(true).unwrap();
    let mut got = Vec::new();
    for k in 0..60u8 {
        let sent = Instant::now();
        s.write_all(&[k; 100]).unwrap();
        let mut reply = [0u8; 100];
        s.read_exact(&mut reply).unwrap();
        // Out and back, each at least delay - jitter.
        assert!(sent.elapsed() >= Duration::from_millis(4), "chunk {k}");
        got.extend_from_slice(&reply);
    }
    let want: Vec<u8> = (0..60u8).flat_map(|k| [k; 100]).collect();
    assert_eq!(
        got, want,
        "a lost chunk is late, never missing or reordered"
    );
    let c = proxy.counts();
    assert!(c.lost > 0, "{c:?}");
    assert_eq!((c.bytes_up, c.bytes_down), (6000, 6000));
    assert_eq!(c.connections, 1);
}

#[test]
fn a_cut_closes_the_link_and_refuses_it_until_the_cut_is_over() {
    let proxy = Proxy::start(local(), echo(), LinkShape::default(), 1).unwrap();
    let mut s = TcpStream::connect(proxy.addr()).unwrap();
    s.write_all(b"up").unwrap();
    let mut two = [0u8; 2];
    s.read_exact(&mut two).unwrap();
    proxy.cut(Duration::from_millis(300));
    let mut rest = Vec::new();
    assert!(matches!(s.read_to_end(&mut rest), Ok(0) | Err(_)));
    let mut refused = TcpStream::connect(proxy.addr()).unwrap();
    refused
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    assert!(matches!(refused.read(&mut two), Ok(0) | Err(_)));
    std::thread::sleep(Duration::from_millis(350));
    let mut back = TcpStream::connect(proxy.addr()).unwrap();
    back.write_all(b"ok").unwrap();
    back.read_exact(&mut two).unwrap();
    assert_eq!(&two, b"ok");
}
