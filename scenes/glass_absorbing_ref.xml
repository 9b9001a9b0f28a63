<!-- Coloured glass: the physical reference of glass_absorbing.xml:
     volpath + dielectric + a homogeneous interior (albedo 0, sigma_t = sigma_a * scale).
     python -c "import mi_local, mitsuba as mi; mi_local.register(); mi.util.write_bitmap('a.exr', mi.render(mi.load_file('scenes/glass_absorbing_ref.xml')))" -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="12"/>
    <default name="int_ior" value="bk7"/>
    <default name="sigma_a" value="0.2, 0.6, 1.0"/>
    <default name="scale" value="1.5"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="22"/>
        <transform name="to_world">
            <lookat origin="0.6, -4.5, 2.2" target="0, 0, 0.6" up="0, 0, 1"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="constant">
        <rgb name="radiance" value="0.35, 0.4, 0.5"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.8"/>
            <rotate x="1" angle="20"/>
            <translate x="1.5" y="-1" z="3.5"/>
        </transform>
        <boolean name="flip_normals" value="true"/>
        <emitter type="area">
            <rgb name="radiance" value="6, 6, 5.5"/>
        </emitter>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.15"/>
                <rgb name="color1" value="0.8"/>
                <transform name="to_uv">
                    <scale value="8"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <!-- Clear of the floor: an absorbing glass must not share a surface with another shape. -->
    <shape type="sphere" id="glass">
        <point name="center" value="0, 0, 0.75"/>
        <float name="radius" value="0.7"/>
        <bsdf type="dielectric">
            <string name="int_ior" value="$int_ior"/>
        </bsdf>
        <medium type="homogeneous" name="interior">
            <float name="albedo" value="0"/>
            <rgb name="sigma_t" value="$sigma_a"/>
            <float name="scale" value="$scale"/>
        </medium>
    </shape>
</scene>
